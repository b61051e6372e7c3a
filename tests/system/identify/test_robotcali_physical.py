"""On the real IRB 120 data the default calibration stays physical: no prior factor at a
bound, every parameter within the certificate's 5 tolerances, and compensating the very
poses it was measured on moves the flange by what a robot can need (issue 31)."""

from __future__ import annotations

import numpy as np
import pytest

from station.compensate.apply import compensate
from station.compensate.frames import Tool
from station.compensate.targets import JOINT_COLUMNS, Targets
from station.identify.calibrate import Settings, calibrate
from station.identify.prior_scale import SCALE_BOUNDS
from station.model.data import read_csv
from station.model.plausibility import judged


@pytest.fixture(scope="module", params=["cartesian", "joints"])
def calibration(request, robotcali_csv):
    data = read_csv(robotcali_csv)
    return data, calibrate(data, Settings(model=request.param, cv_folds=0))


def test_the_chosen_scale_is_off_its_bounds_and_the_parameters_plausible(calibration):
    _, cal = calibration
    final = cal.report.final
    assert final is not None, "the final stage ran"
    chosen = final["candidates"][final["chosen"]]
    assert chosen["implausible"] == []
    for group, factor in chosen["factors"].items():
        assert SCALE_BOUNDS[0] * 1.01 < factor < SCALE_BOUNDS[1] / 1.01, group
    doc = cal.to_json()
    beyond = [p["name"] for p in doc["parameters"] if judged(p)["plausible"] is False]
    assert beyond == []
    # the data push the lengths past the hyperprior: the calibration says so
    assert any(w.kind == "pushed" for w in cal.report.warnings or [])


def test_compensating_the_measured_poses_moves_the_flange_a_plausible_amount(calibration):
    data, cal = calibration
    joints = data.joints_deg
    text = [[repr(float(v)) for v in row] for row in joints]
    targets = Targets("robotcali", "joints", [f"t{k}" for k in range(len(text))],
                      JOINT_COLUMNS, text, joints_deg=joints)
    result = compensate(cal, targets, Tool.flange())
    assert set(result.status) == {"ok"}  # inside the envelope, none implausible
    assert np.quantile(result.correction_mm, 0.99) <= 3.0
    assert np.max(np.abs(result.correction_deg)) <= cal.layout.robot.plausible_correction.joint_deg
