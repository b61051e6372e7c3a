"""A calibration must not depend on the last bits of its input.

The RobotCali poses leave a long, flat valley of near-equal cost. Before the base set broke
its exact ties deterministically, a 1e-9 mm change of the lengths moved the joints fit
from 0.2236 to 0.2162 mm with a different base set (condition number 3e5 -> 0.9e6-1.7e6).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.identify.calibrate import Settings, calibrate
from station.identify.methods.slm import STALL_RTOL, STALL_WINDOW, _stalled
from station.model.data import read_csv


@pytest.mark.parametrize("model", ["joints", "cartesian"])
def test_last_bit_noise_changes_neither_base_set_nor_fit(robotcali_csv, model):
    data = read_csv(robotcali_csv)
    reference = calibrate(data, Settings(model=model, cv_folds=0))
    rng = np.random.default_rng(11)
    for _ in range(2):
        nudged = dataclasses.replace(data, length_mm=data.length_mm + rng.normal(0, 1e-9, 120))
        again = calibrate(nudged, Settings(model=model, cv_folds=0))
        np.testing.assert_array_equal(again.identified, reference.identified)
        assert again.metrics["after"]["rmse_mm"] == pytest.approx(
            reference.metrics["after"]["rmse_mm"], abs=1e-6
        )


def test_stall_rule_looks_at_the_last_window_of_accepted_steps():
    falling = [0.9**k for k in range(30)]  # 10 % per step: never stalled
    assert not _stalled(falling)
    creeping = [1.0 - 1e-5 * k for k in range(30)]  # 1e-5 per step: 1e-4 per window
    assert _stalled(creeping)
    assert not _stalled(creeping[:STALL_WINDOW])  # too few steps to judge
    for drop, stalled in ((2.0 * STALL_RTOL, False), (0.5 * STALL_RTOL, True)):
        assert _stalled([1.0 + drop] + [1.0] * STALL_WINDOW) is stalled
