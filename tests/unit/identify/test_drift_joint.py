"""The drift's shape fitted jointly with the kinematics (`OffsetProblem`, calibrate step
0), the first-order warm-up shape, and the drift test's false-alarm rate."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.benchmarks.synthetic import HOOK_MM, measured_poses, true_values
from station.identify.calibrate import (
    NUISANCE,
    Settings,
    calibrate,
    fit_before,
    prior_sigma,
)
from station.identify.drift import apply_recorded, fit_drift
from station.identify.methods.slm import estimate
from station.identify.problem import OffsetProblem, Problem, Repeats
from station.model.measurement import CableModel
from station.model.parameters import N_PARAMETERS, ParameterLayout
from station.robots import load_robot

SETTINGS = Settings(method="ukf-slm", model="joints", cv_folds=0, hook_mm=HOOK_MM)
LAYOUT = ParameterLayout.for_robot(load_robot("irb120"))


def _warm_up(p: np.ndarray, size_mm: float = 0.3, tau: float = 1 / 3) -> np.ndarray:
    """The virtual cell's creep shape: a first-order rise reaching size_mm at p = 1."""
    return size_mm * -np.expm1(-p / tau) / -np.expm1(-1 / tau)


def _drifting(resolution_deg: float):
    """120 poses, every 11th re-measuring pose 0, 10 s apart, the cable zero warming up
    by 0.3 mm; 5 um noise on the lengths, joints read to `resolution_deg`. (poses, the
    true drift at each)."""
    rng = np.random.default_rng(11)
    data, _ = measured_poses(true_values(LAYOUT, rng), 120, rng, noise_mm=0.005,
                             joint_resolution_deg=resolution_deg)
    n = data.n_poses
    reference = np.zeros(n, bool)
    reference[::11] = True
    joints = data.joints_deg.copy()
    joints[reference] = joints[0]
    lengths = data.length_mm.copy()
    lengths[reference] = lengths[0] + rng.normal(0, 0.005, reference.sum())
    creep = _warm_up(np.arange(n) / (n - 1))
    return dataclasses.replace(data, joints_deg=joints, length_mm=lengths + creep,
                               time_s=1.7e9 + 10.0 * np.arange(n), reference=reference,
                               cartesian_mm=None), creep


@pytest.fixture(scope="module")
def drifting():
    """Joints read exactly: the model fits as well as the visits repeat (5 um)."""
    return _drifting(1e-6)


def test_offset_problem_jacobian_matches_finite_differences(drifting):
    data, _ = drifting
    model = CableModel(LAYOUT, data, "joints")
    values = fit_before(model, data.length_mm, np.array(HOOK_MM))
    free = np.arange(N_PARAMETERS - 8)
    base = Problem(model, data.length_mm, free, values, prior_sigma(LAYOUT),
                   prior_mean=values, length_sigma_mm=0.01)
    columns = np.column_stack([np.linspace(0, 1, data.n_poses), np.linspace(0, 1, 120) ** 2])
    problem = OffsetProblem(base, columns, 5.0)
    x = np.r_[base.x0 + 1e-3, 0.2, -0.1]
    r, jac = problem.residuals_and_jacobian(x)
    assert problem.n_free == free.size + 2 and jac.shape == (data.n_poses, free.size + 2)
    np.testing.assert_allclose(r, base.residuals(x[:-2]) + columns @ x[-2:])
    step = 1e-6
    numeric = np.column_stack([(problem.residuals(x + step * e) - problem.residuals(x - step * e))
                               / (2 * step) for e in np.eye(x.size)])
    np.testing.assert_allclose(jac, numeric, atol=1e-5)
    np.testing.assert_allclose(problem.prior_sigma[-2:], 5.0)
    np.testing.assert_allclose(problem.prior_mean[-2:], 0.0)
    np.testing.assert_allclose(problem.residuals_batch(x[None])[0], r)
    np.testing.assert_allclose(problem.pose_prediction_batch(x[None], 7)[0],
                               r[7] + data.length_mm[7])
    assert type(problem.with_length_sigma(0.02)) is OffsetProblem


def test_offsets_of_exact_data_are_recovered_with_the_anchor():
    """Lengths of a known anchor and cable zero plus a known linear offset, no noise: LM
    on the anchor, the cable zero and the offset's coefficient finds all of them."""
    rng = np.random.default_rng(3)
    data, true_mm = measured_poses(true_values(LAYOUT, rng), 60, rng, noise_mm=0.0)
    tau = np.linspace(0.0, 1.0, data.n_poses)[:, None]
    model = CableModel(LAYOUT, data, "joints")
    truth = fit_before(model, true_mm, np.array(HOOK_MM))
    start = truth.copy()
    start[NUISANCE] += [0.5, -0.4, 0.3, 0.2]
    measured = model.predict(truth) + 0.25 * tau[:, 0]
    problem = OffsetProblem(Problem(model, measured, NUISANCE, start, np.ones(N_PARAMETERS)),
                            tau, 1.0)
    found = estimate(problem, problem.x0)
    assert problem.offsets(found.x)[0] == pytest.approx(0.25, abs=1e-6)
    np.testing.assert_allclose(problem.values(found.x), truth, atol=1e-6)


def test_a_warm_up_is_fitted_with_its_time_constant_jointly_with_the_kinematics(drifting):
    data, creep = drifting
    cal = calibrate(data, SETTINGS)
    doc = cal.to_json()["drift"]
    assert doc["status"] == "found" and doc["shape"] == "warm-up", doc["message"]
    # the visits span rows 0-110; the warm-up's T is a third of 119 rows of 10 s
    assert doc["time_constant"] == pytest.approx(1190 / 3, rel=0.05)
    assert doc["time_constant_tau"] == pytest.approx(doc["time_constant"] / 1100)
    assert "first-order warm-up" in doc["message"]
    removed = data.length_mm - apply_recorded(data, doc).length_mm
    visits_only = fit_drift(data.time_s, data.length_mm, data.reference)
    span = slice(0, 111)  # the drift is held after the last visit, not extrapolated
    joint_error = (removed - creep)[span]
    visit_error = (visits_only.drift_mm(data.time_s) - creep)[span]
    # every pose informs the shape: its error is less than half the visits' alone
    assert np.std(joint_error) < 0.0015
    assert np.std(joint_error) < 0.5 * np.std(visit_error)
    assert np.sqrt(np.mean(joint_error**2)) < 0.6 * np.sqrt(np.mean(visit_error**2))


def test_visits_keep_their_weight_when_the_model_fits_worse_than_they_repeat():
    """Joints read to 0.01 deg: the poses scatter by 18 um about the model, the visits by
    5 um about the drift. Whitened as repeats (`Repeats`), the visits still lead the
    drift's shape and the joint fit does not fall behind the visits alone."""
    data, creep = _drifting(0.01)
    doc = calibrate(data, SETTINGS).to_json()["drift"]
    removed = data.length_mm - apply_recorded(data, doc).length_mm
    visits_only = fit_drift(data.time_s, data.length_mm, data.reference)
    span = slice(0, 111)
    joint_rms = np.sqrt(np.mean((removed - creep)[span] ** 2))
    visit_rms = np.sqrt(np.mean((visits_only.drift_mm(data.time_s) - creep)[span] ** 2))
    assert joint_rms < 0.95 * visit_rms


def test_the_drift_test_keeps_its_false_alarm_rate():
    """Visits of pure noise: a drift is found in at most ~ALPHA of collections, although
    the shape is picked from several (Bonferroni; testing the pick at ALPHA itself called
    about 6 % of them drifting)."""
    rng = np.random.default_rng(5)
    reference = np.zeros(130, bool)
    reference[::12] = True
    found = sum(fit_drift(None, 850.0 + rng.normal(0, 0.0045, 130), reference).found
                for _ in range(400))
    assert found / 400 < 0.03


def test_repeated_rows_are_whitened_by_their_covariance():
    """Visits share their pose's model error s_m^2 = sigma_L^2 - s_v^2 on top of their own
    noise s_v^2: the whitened rows have covariance sigma_L^2 I, the other rows are kept."""
    rows = np.array([1, 4, 6, 9])
    repeats = Repeats(rows, noise_mm=0.004, length_sigma_mm=0.02)
    whiten = repeats.apply(np.eye(12))  # the transform as a matrix
    covariance = np.eye(12) * 0.02**2
    block = np.ix_(rows, rows)
    covariance[block] = 0.004**2 * np.eye(4) + (0.02**2 - 0.004**2)
    np.testing.assert_allclose(whiten @ covariance @ whiten.T, 0.02**2 * np.eye(12), atol=1e-15)
    others = np.setdiff1d(np.arange(12), rows)
    np.testing.assert_array_equal(whiten[np.ix_(others, others)], np.eye(others.size))
    # a model as good as the visits' repeatability leaves them as they are
    np.testing.assert_allclose(Repeats(rows, 0.004, 0.004).apply(np.eye(12)), np.eye(12))
