"""Recorded sessions replayed through identification: the figures in recordings/README.md."""

from __future__ import annotations

import numpy as np
import pytest

from station.config.cell import config_from_json
from station.identify.calibrate import Settings, calibrate
from station.identify.metrics import length_metrics
from station.plan.design import candidate_pool
from station.run.sim_cell import sim_settings
from station.session import read_poses, read_session
from station.sim.cell import VirtualCell
from tests.conftest import RECORDINGS

pytestmark = pytest.mark.system

# (prior, fit, model) -> (in-sample RMSE, CV RMSE) documented in recordings/README.md, mm;
# "geometric": --terms none --prior-scale fixed (the tolerance prior as it is), "default":
# --terms auto with the prior's scale chosen by the final stage (identify.candidates).
ROBOTCALI = {
    ("tolerance", "geometric", "joints"): (0.2408, 0.3153),
    ("tolerance", "geometric", "cartesian"): (0.0441, 0.0974),
    ("none", "geometric", "joints"): (0.2244, 0.2837),
    ("none", "geometric", "cartesian"): (0.0758, 0.1156),
    ("tolerance", "default", "joints"): (0.2914, 0.3189),
    ("tolerance", "default", "cartesian"): (0.0309, 0.1418),
}
FITS = {"geometric": {"terms": (), "prior_scale": "fixed"}, "default": {}}
SIM = {"joints": (0.0179, 0.0233), "cartesian": (0.0054, 0.0069)}
SIM_TRUTH = {"joints": 0.0235, "cartesian": 0.0051}  # fresh poses: the plan pool


@pytest.mark.parametrize("prior, fit, model", list(ROBOTCALI))
def test_robotcali_recording_gives_the_documented_figures(prior, fit, model):
    data = read_poses(RECORDINGS / "robotcali_120.h5")
    calibration = calibrate(data, Settings(model=model, prior=prior, **FITS[fit]))
    after, cv = ROBOTCALI[(prior, fit, model)]
    assert calibration.metrics["after"]["rmse_mm"] == pytest.approx(after, abs=5e-4)
    assert calibration.metrics["cv"]["rmse_mm"] == pytest.approx(cv, abs=5e-4)


@pytest.fixture(scope="module")
def sim_recording():
    path = RECORDINGS / "sim_irb120_seed0.h5"
    session = read_session(path)
    assert session.complete and len(session.done_plan_indices) == 120
    config = config_from_json(session.config["cell"])
    cell = VirtualCell(sim_settings(config, seed=0))  # the hidden truth, rebuilt; no fakes
    rng = np.random.default_rng(7919)
    fresh = cell.fresh_poses(candidate_pool(config.plan_settings(n=120, seed=0), 300, rng))
    return read_poses(path), config, fresh


@pytest.mark.parametrize("model", list(SIM))
def test_sim_recording_calibrates_to_the_true_cell(sim_recording, model):
    data, config, fresh = sim_recording
    calibration = calibrate(data, Settings(model=model, hook_mm=tuple(config.geometry.hook_mm)))
    after, cv = SIM[model]
    assert calibration.metrics["after"]["rmse_mm"] == pytest.approx(after, abs=5e-4)
    assert calibration.metrics["cv"]["rmse_mm"] == pytest.approx(cv, abs=5e-4)
    truth = length_metrics(calibration.predict_mm(fresh) - fresh.length_mm)
    nominal = length_metrics(calibration.predict_mm(fresh, calibrated=False) - fresh.length_mm)
    assert truth["rmse_mm"] == pytest.approx(SIM_TRUTH[model], abs=5e-4)
    assert truth["rmse_mm"] <= 0.04 < nominal["rmse_mm"]
