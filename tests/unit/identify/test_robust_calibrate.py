"""The default fit is a robust M-estimate: gross blocks found and reported, no cap, the
plain fit kept for `loss linear`; the cable-zero drift fitted from reference visits."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.benchmarks.synthetic import HOOK_MM, measured_poses, true_values
from station.errors import StationError
from station.identify.calibrate import Settings, calibrate
from station.model.calibration_report import FindingKind
from station.model.parameters import ParameterLayout
from station.robots import load_robot

SETTINGS = Settings(method="ukf-slm", model="joints", cv_folds=0, hook_mm=HOOK_MM)


@pytest.fixture(scope="module")
def poses():
    rng = np.random.default_rng(7)
    layout = ParameterLayout.for_robot(load_robot("irb120"))
    data, true_mm = measured_poses(true_values(layout, rng), 120, rng, noise_mm=0.02)
    return data, true_mm


def _with_lengths(data, lengths, **changes):
    return dataclasses.replace(data, length_mm=lengths, **changes)


def test_a_block_of_15_bad_poses_is_flagged_and_reported_as_one_block(poses):
    data, true_mm = poses
    lengths = data.length_mm.copy()
    lengths[40:55] += np.linspace(0.5, 3.0, 15)  # a slipped hook: 15 poses in a row
    cal = calibrate(_with_lengths(data, lengths), SETTINGS)
    assert cal.outliers == list(range(40, 55))  # all of them, and nothing else: no cap
    assert cal.report.outlier_blocks == [(40, 54)]
    assert cal.report.outlier_share == pytest.approx(15 / 120)
    assert any("12% of the poses are outliers" in w.text for w in cal.report.warnings)
    assert cal.report.robust["loss"] == "tukey" and cal.report.robust["converged"]
    # the fit is as good as without the block, judged by the true lengths
    clean = calibrate(data, SETTINGS)
    good = np.setdiff1d(np.arange(120), np.arange(40, 55))
    err = np.sqrt(np.mean((cal.predict_mm(data) - true_mm)[good] ** 2))
    err_clean = np.sqrt(np.mean((clean.predict_mm(data) - true_mm)[good] ** 2))
    assert err < 1.1 * err_clean


def test_clean_poses_flag_nothing_and_match_the_plain_fit(poses):
    data, _ = poses
    robust = calibrate(data, SETTINGS)
    plain = calibrate(data, dataclasses.replace(SETTINGS, loss="linear"))
    assert robust.outliers == [] and robust.report.outlier_blocks == []
    assert robust.report.warnings == []
    # nothing rejected: the calibration is the plain fit itself
    np.testing.assert_array_equal(robust.values, plain.values)
    assert plain.report.robust == {"loss": "linear"}
    assert robust.to_json()["settings"]["loss"] == "tukey"


def _with_reference_visits(data, drift_mm):
    """Every 11th pose re-measures pose 0, at 10 s per pose; the cable zero drifts."""
    n = data.n_poses
    reference = np.zeros(n, bool)
    reference[::11] = True
    joints = data.joints_deg.copy()
    joints[reference] = joints[0]
    lengths = data.length_mm.copy()
    lengths[reference] = lengths[0] + np.random.default_rng(1).normal(0, 0.02, reference.sum())
    lengths[0] = lengths[reference][0]
    t = 1.7e9 + 10.0 * np.arange(n)
    lengths = lengths + drift_mm(np.arange(n) / (n - 1))
    return dataclasses.replace(data, joints_deg=joints, length_mm=lengths, time_s=t,
                               reference=reference, cartesian_mm=None)


def test_reference_visits_without_drift_report_it_below_the_noise(poses):
    data, _ = poses
    cal = calibrate(_with_reference_visits(data, lambda p: 0.0 * p), SETTINGS)
    drift = cal.to_json()["drift"]
    assert drift["status"] == "below_noise", drift["message"]
    assert drift["n_visits"] == 11


def test_a_drift_is_found_from_the_visits_and_removed(poses):
    data, _ = poses
    drifting = _with_reference_visits(data, lambda p: 0.4 * p)
    cal = calibrate(drifting, SETTINGS)
    drift = cal.to_json()["drift"]
    assert drift["status"] == "found", drift["message"]
    assert drift["range_mm"] == pytest.approx(0.4 * 110 / 119, abs=0.03)
    ignored = calibrate(dataclasses.replace(drifting, reference=None), SETTINGS)
    assert ignored.to_json()["drift"]["status"] == "no_reference"
    assert "could not be estimated" in ignored.to_json()["drift"]["message"]
    assert cal.metrics["after"]["rmse_mm"] < 0.5 * ignored.metrics["after"]["rmse_mm"]


def test_an_unknown_loss_is_bad_input(poses):
    with pytest.raises(StationError, match="unknown loss"):
        calibrate(poses[0], dataclasses.replace(SETTINGS, loss="cauchy"))


def test_keep_outliers_reports_the_block_but_fits_every_pose(poses):
    data, _ = poses
    lengths = data.length_mm.copy()
    lengths[40:55] += 2.0
    cal = calibrate(_with_lengths(data, lengths),
                    dataclasses.replace(SETTINGS, exclude_outliers=False))
    assert cal.outliers == []  # nothing excluded
    assert cal.report.outliers_kept == list(range(40, 55))
    assert cal.report.outlier_blocks == [(40, 54)]
    assert any(w.kind is FindingKind.OUTLIERS_KEPT for w in cal.report.warnings)


def test_a_drift_in_pose_order_without_timestamps_is_found_and_refined(poses):
    data, _ = poses
    drifting = dataclasses.replace(_with_reference_visits(data, lambda p: 0.4 * p), time_s=None)
    cal = calibrate(drifting, SETTINGS)
    drift = cal.to_json()["drift"]
    assert drift["status"] == "found" and drift["clock"] == "row", drift["message"]
    assert drift["range_mm"] == pytest.approx(0.4 * 110 / 119, abs=0.03)
