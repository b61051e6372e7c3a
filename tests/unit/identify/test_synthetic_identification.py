"""Identification recovers known parameters: held-out prediction within 1.5 sigma."""

from __future__ import annotations

import numpy as np
import pytest

from station.benchmarks.synthetic import measured_poses, true_values
from station.identify.calibrate import Settings, calibrate
from station.model.calibration import Calibration
from station.model.parameters import ParameterLayout
from station.robots import load_robot

NOISE_MM = 0.05


@pytest.fixture(scope="module")
def cell():
    rng = np.random.default_rng(42)
    layout = ParameterLayout.for_robot(load_robot("irb120"))
    truth = true_values(layout, rng)
    train, _ = measured_poses(truth, 120, rng, noise_mm=NOISE_MM)
    test, test_true = measured_poses(truth, 300, rng, noise_mm=NOISE_MM)
    return train, test, test_true


@pytest.mark.parametrize("model", ["joints", "cartesian"])
@pytest.mark.parametrize("method", ["lm", "ukf-slm"])
def test_held_out_prediction_within_noise(cell, model, method):
    train, test, test_true = cell
    calibration: Calibration = calibrate(
        train, Settings(method=method, model=model, cv_folds=0, hook_mm=(5.0, -3.0, 40.0))
    )
    predicted = calibration.predict_mm(test)
    rmse_measured = np.sqrt(np.mean((predicted - test.length_mm) ** 2))
    rmse_true = np.sqrt(np.mean((predicted - test_true) ** 2))
    nominal = calibration.predict_mm(test, calibrated=False)
    rmse_nominal = np.sqrt(np.mean((nominal - test.length_mm) ** 2))
    assert rmse_measured <= 1.5 * NOISE_MM, (rmse_measured, rmse_true, rmse_nominal)
    assert rmse_nominal > 3 * rmse_measured  # the calibration did something
