r"""`ekf`: the extended Kalman filter over the parameters (the paper's M1).

State x = the free parameters, identity process model x_{i+1} = x_i (constant
parameters; a tiny process noise keeps P positive definite), one cable-length
measurement per update, z_i = L_i with h_i(x) the predicted length of pose i. The filter
linearises h_i at the prior: H_i = dL_i/dx, the analytic Jacobian row of pose i
(Kalman 1960; e.g. Simon, "Optimal State Estimation", 2006, ch. 13):

    K = P H^T (H P H^T + R)^-1,   x <- x + K (z - h(x)),   P <- (I - K H) P (I - K H)^T + K R K^T

with filterpy's ExtendedKalmanFilter (Joseph-form update). Prior: x_0 from the nominal
fit, P_0 = diag(prior_sigma^2); R = sigma_L^2 with the UKF's measurement sigma, so the two
filters are compared on equal terms. One pass over the poses.

A one-pose Problem per pose gives h_i and H_i together from one forward-kinematics call
on that pose alone (the full Problem would recompute all N rows for every update).
"""

from __future__ import annotations

import time

import numpy as np
from filterpy.kalman import ExtendedKalmanFilter

from station.identify.methods.kalman import PASSES, close, initialise, run_passes
from station.identify.problem import Problem
from station.identify.result import Result
from station.model.choices import ModelKind
from station.model.data import PoseData
from station.model.kinematics import Geometry, forward_position_mm


def pose_problems(problem: Problem) -> list[Problem]:
    """One single-pose Problem per pose (measured 0, so its residual is the prediction).

    Built through the public model API: the joint angles, and for the cartesian model
    the controller position, recovered as the zeroth-order position plus nominal FK.
    """
    model = problem.model
    joints_deg = np.degrees(model.q_rad)
    cartesian = None
    if model.kind is ModelKind.CARTESIAN:
        values = problem.values(problem.x0)
        base_mm = model.hook_positions_mm(values) - forward_position_mm(
            model.q_rad, model.layout.geometry(values)
        )
        cartesian = base_mm + forward_position_mm(model.q_rad, Geometry.nominal(model.layout.robot))
    full_prior = np.ones(problem.base_values.size)
    full_prior[problem.free] = problem.prior_sigma
    problems = []
    for i in range(problem.n_poses):
        source = getattr(model, "data", None)  # a TermModel keeps its poses
        one = source.subset(np.array([i])) if source is not None else PoseData(
            joints_deg=joints_deg[i : i + 1],
            length_mm=problem.measured_mm[i : i + 1],
            cartesian_mm=None if cartesian is None else cartesian[i : i + 1],
        )
        pose_model = model.for_data(one)
        problems.append(
            Problem(pose_model, np.zeros(1), problem.free, problem.base_values, full_prior)
        )
    return problems


class _Linearisation:
    """h_i(x) and H_i(x) for filterpy, computed together once per update."""

    def __init__(self, problems: list[Problem]):
        self.problems = problems
        self.key: tuple[int, bytes] | None = None
        self.h = np.zeros(1)
        self.jac = np.zeros((1, 1))

    def _at(self, x: np.ndarray, pose: int) -> None:
        key = (pose, x.tobytes())
        if key != self.key:
            self.h, self.jac = self.problems[pose].residuals_and_jacobian(x)
            self.key = key

    def jacobian(self, x: np.ndarray, pose: int) -> np.ndarray:
        self._at(x, pose)
        return self.jac

    def measurement(self, x: np.ndarray, pose: int) -> np.ndarray:
        self._at(x, pose)
        return self.h


def estimate(
    problem: Problem,
    x0: np.ndarray,
    *,
    seed: int = 0,
    measurement_sigma_mm: float | None = None,
    passes: int = PASSES,
) -> Result:
    del seed  # deterministic
    start = time.perf_counter()
    n = problem.n_free
    ekf = ExtendedKalmanFilter(dim_x=n, dim_z=1)
    initialise(ekf, problem, x0, measurement_sigma_mm)
    linear = _Linearisation(pose_problems(problem))

    def update(pose: int) -> None:
        ekf.update(np.array([problem.measured_mm[pose]]), HJacobian=linear.jacobian,
                   Hx=linear.measurement, args=(pose,), hx_args=(pose,))

    history = run_passes(ekf, problem, passes, update)
    x = np.array(ekf.x, float).reshape(n)
    return close(problem, x, problem.sigma(x), problem.residuals(x), history, passes, start)
