"""The run layer's request objects: every option in one place, bad values refused before
any work, and the settings they mean for a cell or a data file."""

from __future__ import annotations

import pytest

from station.config.cell import load_config
from station.errors import StationError
from station.run.identify import IdentifyRequest
from station.run.plan import PlanRequest


def test_a_plan_request_overrides_only_what_it_gives():
    cell = load_config(None)
    default = PlanRequest(n_poses=40, seed=3).settings(cell)
    assert default == cell.plan_settings(n=40, seed=3)
    given = PlanRequest(n_poses=40, robot="irb120", anchor_mm=(1.0, 2.0, 3.0),
                        cable_range_mm=(150.0, 900.0), pool_size=500).settings(cell)
    assert (given.anchor_mm, given.cable_range_mm, given.pool_size) == (
        (1.0, 2.0, 3.0), (150.0, 900.0), 500)
    assert given.hook_mm == default.hook_mm and given.workspace == default.workspace


@pytest.mark.parametrize(("field", "value", "says"), [
    ("reference_every", 0, "--reference-every 0: must be at least 1"),
    ("target_mm", 0.0, "--target-mm 0 must be > 0"),
    ("length_sigma_mm", -1.0, "--length-sigma-mm -1 must be > 0"),
])
def test_a_plan_request_refuses_bad_values_at_once(field, value, says):
    with pytest.raises(StationError, match=says):
        PlanRequest(**{field: value})


def test_an_identify_request_means_the_settings_of_its_geometry(robotcali_csv):
    request = IdentifyRequest(method="lm", model="cartesian", cv_folds=4, seed=2,
                              prior="none", loss="linear", exclude_outliers=False,
                              length_sigma_mm=0.05, hook_mm=(1.0, 2.0, 3.0),
                              hook_sigma_mm=0.5)
    geometry = request.geometry(robotcali_csv)  # a CSV records no cell
    assert (geometry.hook_mm, geometry.hook_origin, geometry.robot) == (
        (1.0, 2.0, 3.0), "--hook", "irb120")
    settings = request.settings(geometry)
    assert (settings.method, settings.model, settings.cv_folds, settings.seed) == (
        "lm", "cartesian", 4, 2)
    assert (settings.prior, settings.loss, settings.exclude_outliers) == ("none", "linear", False)
    assert settings.length_sigma_mm == 0.05 and settings.geometry_sigma.hook_mm == 0.5
    assert settings.hook_mm == (1.0, 2.0, 3.0)


def test_one_default_model_decided_by_the_data(robotcali_csv):
    """Issue 24: cartesian for every front end, joints for data without controller
    positions, said in a note; a model asked for is kept."""
    from station.model.data import PoseData
    from station.session.pose_files import load_poses

    data = load_poses(robotcali_csv)
    assert IdentifyRequest().for_data(data) == (IdentifyRequest(model="cartesian"), "")
    bare = PoseData(data.joints_deg, data.length_mm, source="bare.csv")
    request, note = IdentifyRequest().for_data(bare)
    assert request.model == "joints" and note.startswith("model: joints (bare.csv has no "
                                                         "controller positions x,y,z")
    asked = IdentifyRequest(model="joints")
    assert asked.for_data(data) == (asked, "")
