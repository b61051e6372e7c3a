"""The paper's comparator estimators (ekf, bas, pso, de, rbf) on small known problems."""

from __future__ import annotations

import json

import numpy as np
import pytest

from station.benchmarks.synthetic import synthetic_poses
from station.identify import get_estimator
from station.identify.calibrate import prior_sigma
from station.identify.methods.ekf import pose_problems
from station.identify.prior import GeometrySigma
from station.identify.problem import Problem
from station.model.correction import RBFCorrection, correction_from_json
from station.model.measurement import CableModel
from station.model.parameters import ANCHOR, CABLE_ZERO, ParameterLayout
from station.robots import load_robot

LAYOUT = ParameterLayout.for_robot(load_robot("irb120"))
# a2, d4, theta3, the anchor and the cable zero: well determined by random poses.
FREE = np.array([4, 13, 11, 24, 25, 26, 30])


def small_problem(model: str = "joints", n_poses: int = 60) -> tuple[Problem, np.ndarray]:
    """A known least-squares problem: synthetic poses, 7 free parameters, start off truth."""
    data, truth = synthetic_poses(n_poses, seed=3, noise_mm=0.01)
    start = truth.copy()
    start[FREE] = 0.0  # kinematic deviations at nominal
    start[ANCHOR] = truth[ANCHOR] + [2.0, -1.5, 1.0]
    start[CABLE_ZERO] = truth[CABLE_ZERO] - 1.0
    # The anchor and cable zero start 1-2 mm off: a geometry known to a few mm, which
    # sets the population methods' search scale and the filters' initial covariance.
    sigma = prior_sigma(LAYOUT, GeometrySigma(anchor_mm=5.0, hook_mm=5.0, cable_zero_mm=5.0))
    problem = Problem(CableModel(LAYOUT, data, model), data.length_mm, FREE, start, sigma)
    return problem, truth[FREE]


def cost(problem: Problem, x: np.ndarray) -> float:
    r = problem.residuals(x)
    return float(r @ r)


@pytest.mark.parametrize("model", ["joints", "cartesian"])
def test_batched_residuals_match_problem_residuals(model):
    problem, truth = small_problem(model)
    rng = np.random.default_rng(1)
    xs = problem.x0 + rng.normal(size=(5, problem.n_free)) * problem.prior_sigma
    values = problem.values_batch(xs)
    batch = problem.model.predict_many(values, chunk_rows=130) - problem.measured_mm  # chunks
    np.testing.assert_allclose(batch, problem.residuals_batch(xs), atol=1e-12)
    for x, row in zip(xs, batch, strict=True):
        np.testing.assert_allclose(row, problem.residuals(x), atol=1e-9)


@pytest.mark.parametrize("model", ["joints", "cartesian"])
def test_ekf_pose_rows_match_the_full_jacobian(model):
    problem, _ = small_problem(model, n_poses=12)
    x = problem.x0 + 0.3 * problem.prior_sigma
    r, jac = problem.residuals_and_jacobian(x)
    predicted = r + problem.measured_mm
    for i, one in enumerate(pose_problems(problem)):
        h, row = one.residuals_and_jacobian(x)
        assert h[0] == pytest.approx(predicted[i], abs=1e-9)
        np.testing.assert_allclose(row[0], jac[i], atol=1e-9)


@pytest.mark.parametrize("method", ["bas", "pso", "de", "ekf"])
def test_reduces_the_cost_from_the_start(method):
    problem, truth = small_problem()
    result = get_estimator(method)(problem, problem.x0, seed=0)
    start_cost = cost(problem, problem.x0)
    assert cost(problem, result.x) < 0.25 * start_cost
    np.testing.assert_allclose(result.residuals_mm, problem.residuals(result.x))
    assert result.rmse_mm == pytest.approx(np.sqrt(cost(problem, result.x) / problem.n_poses))
    assert result.history and result.history[-1] <= result.history[0] + 1e-12
    assert result.sigma.shape == (problem.n_free,) and result.elapsed_s > 0
    assert result.status in ("converged", "max_iterations") and result.message


@pytest.mark.parametrize("method", ["bas", "pso"])
def test_swarm_and_beetle_approach_the_truth_on_the_anchor(method):
    problem, truth = small_problem()
    result = get_estimator(method)(problem, problem.x0, seed=0)
    anchor = slice(3, 6)  # FREE positions of anchor x, y, z
    start_error = np.linalg.norm(problem.x0[anchor] - truth[anchor])
    assert np.linalg.norm(result.x[anchor] - truth[anchor]) < 0.5 * start_error


@pytest.mark.parametrize("method", ["bas", "pso", "de"])
def test_stochastic_methods_are_deterministic_given_the_seed(method):
    problem, _ = small_problem(n_poses=30)
    estimate = get_estimator(method)
    first = estimate(problem, problem.x0, seed=7)
    again = estimate(problem, problem.x0, seed=7)
    other = estimate(problem, problem.x0, seed=8)
    np.testing.assert_array_equal(first.x, again.x)
    assert not np.array_equal(first.x, other.x)


def test_de_answer_is_not_polished_to_the_least_squares_optimum():
    problem, _ = small_problem()
    de = get_estimator("de")(problem, problem.x0, seed=0)
    lm = get_estimator("lm")(problem, problem.x0)
    assert cost(problem, lm.x) < cost(problem, de.x)


def test_rbf_keeps_the_parameters_and_learns_the_residual():
    problem, _ = small_problem(n_poses=80)
    result = get_estimator("rbf")(problem, problem.x0, seed=0)
    np.testing.assert_array_equal(result.x, problem.x0)
    assert result.correction is not None
    joints = np.degrees(problem.model.q_rad)
    np.testing.assert_allclose(
        result.residuals_mm, problem.residuals(problem.x0) + result.correction.predict_mm(joints)
    )
    assert result.rmse_mm < 0.5 * np.sqrt(cost(problem, problem.x0) / problem.n_poses)
    assert "smoothing" in result.message


def test_rbf_correction_json_round_trip():
    rng = np.random.default_rng(2)
    joints = rng.uniform(-90, 90, (40, 6))
    values = np.sin(np.radians(joints[:, 0])) + 0.01 * joints[:, 1]
    correction = RBFCorrection(joints, values, smoothing=0.5)
    doc = json.loads(json.dumps(correction.to_json()))
    back = correction_from_json(doc)
    query = rng.uniform(-90, 90, (25, 6))
    np.testing.assert_array_equal(back.predict_mm(query), correction.predict_mm(query))
    assert back.to_json() == doc
    assert correction.predict_mm(query[0]).shape == (1,)


@pytest.mark.parametrize(
    "change, error",
    [
        ({"kind": "spline"}, ValueError),
        ({"kernel": "no-such-kernel"}, ValueError),
        ({"correction_mm": [1.0, 2.0]}, ValueError),
    ],
)
def test_malformed_correction_json_is_rejected(change, error):
    joints = np.random.default_rng(0).uniform(-90, 90, (10, 6))
    doc = {**RBFCorrection(joints, np.arange(10.0)).to_json(), **change}
    with pytest.raises(error):
        correction_from_json(doc)
    with pytest.raises(KeyError):
        correction_from_json({"kind": "rbf"})


def test_our_ukf_steps_are_filterpys():
    """station.identify.methods.ukf does filterpy's Merwe sigma points, predict and update in
    closed form (without importing filterpy): the same numbers."""
    from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

    from station.identify.methods.ukf import ALPHA, BETA, KAPPA, _ParameterUKF, _SigmaPoints

    rng = np.random.default_rng(3)
    n = 5
    ours, theirs = _SigmaPoints(n, ALPHA, BETA, KAPPA), MerweScaledSigmaPoints(
        n, alpha=ALPHA, beta=BETA, kappa=KAPPA)
    np.testing.assert_allclose(ours.Wm, theirs.Wm)
    np.testing.assert_allclose(ours.Wc, theirs.Wc)
    a = rng.normal(size=(n, n))
    P, x = a @ a.T + n * np.eye(n), rng.normal(size=n)
    np.testing.assert_allclose(ours.sigma_points(x, P), theirs.sigma_points(x, P), atol=1e-12)

    def hx(state):
        return np.array([np.sin(state[0]) + state[1] * state[2] + state[3] ** 2 - state[4]])

    reference = UnscentedKalmanFilter(dim_x=n, dim_z=1, dt=1.0, hx=hx,
                                      fx=lambda state, dt: state, points=theirs)
    filt = _ParameterUKF(ours)
    for f in (reference, filt):
        f.x, f.P, f.Q, f.R = x.copy(), P.copy(), 1e-4 * np.eye(n), np.array([[0.01]])
    for z in (0.3, -0.2, 1.1):
        reference.predict()
        reference.update(np.array([z]))
        filt.predict()
        filt.update_scalar(z, np.array([hx(s)[0] for s in filt.sigmas_f]))
        np.testing.assert_allclose(filt.x, reference.x, atol=1e-10)
        np.testing.assert_allclose(filt.P, reference.P, atol=1e-10)
