"""station.identify.anchor: poses of another cell are told by the anchor they fit."""

from __future__ import annotations

import numpy as np

from station.identify.anchor import FOREIGN_ANCHOR_SHIFT_MM, MIN_POSES, refit_anchor
from station.model.data import PoseData
from station.model.measurement import CableModel
from station.model.parameters import ANCHOR, CABLE_ZERO
from tests.compensation import truth_calibration


def poses(calibration, shift_mm: np.ndarray, n: int = 40, seed: int = 1) -> PoseData:
    """Cable lengths the calibration's robot gives at random joints, with the cable's
    anchor moved by `shift_mm` (another cell's mount) and 0.01 mm noise."""
    rng = np.random.default_rng(seed)
    q = rng.uniform([-150, -60, -60, -150, -90, -150], [150, 60, 40, 150, 90, 150], (n, 6))
    values = calibration.values.copy()
    values[ANCHOR] += shift_mm
    model = CableModel(calibration.layout, PoseData(q, np.ones(n)), "joints")
    return PoseData(q, model.predict(values) + rng.normal(0.0, 0.01, n))


def test_the_same_cell_keeps_its_anchor():
    cal = truth_calibration()
    refit = refit_anchor(cal, poses(cal, np.zeros(3)))
    assert refit.anchor_shift_mm < 0.05 and not refit.foreign and refit.warning() == ""
    assert abs(refit.cable_zero_mm - cal.values[CABLE_ZERO]) < 0.05


def test_another_cells_poses_move_the_anchor_and_say_so():
    cal = truth_calibration()
    refit = refit_anchor(cal, poses(cal, np.array([150.0, 80.0, -40.0])))
    assert abs(refit.anchor_shift_mm - np.linalg.norm([150.0, 80.0, -40.0])) < 1.0
    assert refit.foreign and refit.anchor_shift_mm > FOREIGN_ANCHOR_SHIFT_MM
    assert refit.refit_rmse_mm < 0.05 < refit.rmse_mm
    text = refit.warning()
    assert text.startswith("warning: these poses look like another cell's") and "\n" not in text
    assert refit.to_json()["foreign"] is True


def test_too_few_poses_are_not_fitted():
    cal = truth_calibration()
    assert refit_anchor(cal, poses(cal, np.zeros(3), n=MIN_POSES - 1)) is None
