"""MAP identification: the augmented objective, the gauge convention, the prior's hold."""

from __future__ import annotations

import numpy as np
import pytest

from station.benchmarks.synthetic import measured_poses, synthetic_poses, true_values
from station.identify.calibrate import Settings, calibrate, prior_sigma
from station.identify.methods.slm import TERMINATIONS
from station.identify.prior import GAUGE_FIXED, GeometrySigma, determined, gauge_fixed
from station.identify.problem import Problem
from station.model.data import PoseData
from station.model.measurement import CableModel
from station.model.parameters import N_PARAMETERS, ParameterLayout
from station.robots import load_robot

LAYOUT = ParameterLayout.for_robot(load_robot("irb120"))
KNOWN = GeometrySigma(anchor_mm=5.0, hook_mm=1.0, cable_zero_mm=2.0)


def map_problem(model: str) -> tuple[Problem, np.ndarray]:
    data, truth = synthetic_poses(40, seed=4)
    free = np.setdiff1d(np.arange(N_PARAMETERS), gauge_fixed(LAYOUT))
    mean = truth.copy()
    mean[:24] = 0.0
    problem = Problem(
        CableModel(LAYOUT, data, model), data.length_mm, free, mean,
        prior_sigma(LAYOUT, KNOWN), prior_mean=mean, length_sigma_mm=0.05,
    )
    return problem, truth[free]


@pytest.mark.parametrize("model", ["joints", "cartesian"])
def test_map_jacobian_and_gradient_match_finite_differences(model):
    problem, truth = map_problem(model)
    x = truth + 0.3 * problem.prior_sigma * np.cos(np.arange(problem.n_free))
    f, jac = problem.objective_and_jacobian(x)
    assert f.shape == (problem.n_poses + problem.n_free,)
    np.testing.assert_allclose(f, problem.objective(x))
    step = 1e-6 * np.maximum(problem.prior_sigma, 1e-3)
    numeric = np.empty_like(jac)
    for k in range(problem.n_free):
        dx = np.zeros(problem.n_free)
        dx[k] = step[k]
        numeric[:, k] = (problem.objective(x + dx) - problem.objective(x - dx)) / (2 * step[k])
    np.testing.assert_allclose(jac, numeric, rtol=1e-5, atol=1e-6 * np.abs(jac).max())
    # the MAP cost's gradient 2 J_f^T f against differences of the cost itself
    cost = lambda z: float(problem.objective(z) @ problem.objective(z))  # noqa: E731
    gradient = 2.0 * jac.T @ f
    for k in range(problem.n_free):
        dx = np.zeros(problem.n_free)
        dx[k] = step[k]
        fd = (cost(x + dx) - cost(x - dx)) / (2 * step[k])
        assert fd == pytest.approx(gradient[k], rel=1e-5, abs=1e-6 * np.abs(gradient).max())
    # the prior rows: exactly (x - m) / s and diag(1 / s)
    np.testing.assert_allclose(
        f[problem.n_poses :], (x - problem.prior_mean) / problem.prior_sigma
    )
    np.testing.assert_allclose(jac[problem.n_poses :], np.diag(1.0 / problem.prior_sigma))
    cable = problem.residuals(x)
    np.testing.assert_allclose(problem.residuals_of(f), cable)
    np.testing.assert_allclose(
        problem.cost_batch(x[None], cable[None]), [f @ f], rtol=1e-12
    )


def test_the_gauge_convention_removes_exactly_the_null_space():
    """On wide poses the full Jacobian has rank 25: the six gauge-fixed parameters are
    the six exact symmetries, and without them the rest is full rank."""
    rng = np.random.default_rng(0)
    truth = true_values(LAYOUT, rng)
    data, _ = measured_poses(truth, 600, rng)
    jac = CableModel(LAYOUT, data, "joints").predict_and_jacobian(truth)[1]
    scaled = jac / np.linalg.norm(jac, axis=0)
    singular = np.linalg.svd(scaled, compute_uv=False)
    assert np.sum(singular < 1e-9 * singular[0]) == len(GAUGE_FIXED) == 6
    free = np.setdiff1d(np.arange(N_PARAMETERS), gauge_fixed(LAYOUT))
    rest = np.linalg.svd(scaled[:, free], compute_uv=False)
    assert rest[-1] > 1e-3 * rest[0]


def test_the_prior_holds_what_the_poses_cannot_see():
    """Wrist held fixed (joints 4-6 constant): link 4-5 offsets and the hook collapse into
    one point, so no pose tells them apart. The MAP fit keeps them at nominal, says
    "prior", and still fits the cable; --prior none drops them from the base set."""
    rng = np.random.default_rng(7)
    truth = np.zeros(N_PARAMETERS)
    truth[[0, 4, 11]] = [0.3, -0.4, np.radians(0.05)]  # a1, a2, theta3
    truth[24:27], truth[27:30], truth[30] = (450.0, -350.0, 50.0), (5.0, -3.0, 40.0), 12.0
    q = rng.uniform([-80, -30, -40, 0, 0, 0], [80, 50, 30, 0, 0, 0], (80, 6))
    q[:, 3:] = [10.0, 60.0, 20.0]
    exact = PoseData(q, np.ones(len(q)))
    lengths = CableModel(LAYOUT, exact, "joints").predict(truth) + rng.normal(0, 0.01, len(q))
    data = PoseData(q, lengths, source="wrist fixed")
    settings = Settings(method="slm", cv_folds=0, hook_mm=(5.0, -3.0, 40.0), geometry_sigma=KNOWN)
    cal = calibrate(data, settings)
    names = list(LAYOUT.names)
    sigma = cal.prior_sigma
    for name in ("theta4", "alpha4", "d5", "alpha5", "theta5"):
        k = names.index(name)
        assert cal.identified[k] and cal.determined[k] == "prior", name
        assert abs(cal.values[k]) < 0.05 * sigma[k], (name, cal.values[k] / sigma[k])
    assert cal.metrics["after"]["rmse_mm"] < 0.02 < cal.metrics["before"]["rmse_mm"]
    k = names.index("a2")
    assert cal.determined[k] == "data" and cal.values[k] == pytest.approx(-0.4, abs=0.05)
    unregularised = calibrate(data, Settings(method="slm", cv_folds=0, hook_mm=(5.0, -3.0, 40.0),
                                             prior="none"))
    assert not unregularised.identified[names.index("theta4")]


def test_determined_thresholds_and_termination_table():
    assert determined(1.0, 0.3) == "data"
    assert determined(1.0, 0.7) == "partly"
    assert determined(1.0, 0.95) == "prior"
    assert determined(1.0, float("nan")) == "prior"
    converged = [name for name, (ok, _) in TERMINATIONS.items() if ok]
    assert converged == ["gradient", "cost", "step", "stall"]
    assert set(TERMINATIONS) - set(converged) == {"damping", "max_iterations"}


def test_sigma_l_is_estimated_or_configured():
    data, truth = synthetic_poses(80, seed=9, noise_mm=0.05)
    hook = tuple(truth[27:30])
    estimated = calibrate(data, Settings(cv_folds=0, hook_mm=hook, geometry_sigma=KNOWN))
    prior = estimated.report.prior
    assert "estimated" in prior["length_sigma_source"]
    assert 0.03 < prior["length_sigma_mm"] < 0.08  # the noise (0.05) plus joint rounding
    configured = calibrate(
        data, Settings(cv_folds=0, hook_mm=hook, geometry_sigma=KNOWN, length_sigma_mm=0.2)
    )
    assert configured.report.prior["length_sigma_mm"] == 0.2
    assert "configured" in configured.report.prior["length_sigma_source"]


def test_rigid_alignment_absorbs_a_base_motion_and_keeps_shape_errors():
    from scipy.spatial.transform import Rotation

    from station.sim.truth_check import aligned_distances_mm

    rng = np.random.default_rng(2)
    true = rng.uniform(-400, 400, (200, 3))
    moved = Rotation.from_euler("zyx", [0.3, -0.1, 0.05]).apply(true) + [5.0, -2.0, 1.0]
    np.testing.assert_allclose(aligned_distances_mm(moved, true), 0.0, atol=1e-9)
    bent = moved.copy()
    bent[:, 2] += 1e-3 * moved[:, 0]  # a shear no rigid motion undoes
    assert aligned_distances_mm(bent, true).max() > 0.05
