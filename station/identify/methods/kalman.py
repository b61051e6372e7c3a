"""What the Kalman filters (`ekf`, `ukf`) share: parameters as the state, one pose per
update, and the Result after their passes.

The state x is the free parameters, constant but for a tiny process noise
Q = diag((1e-6 sigma_prior)^2); P starts at the prior covariance diag(sigma_prior^2) and
R is the cable length's variance: the MAP problem's sigma_L, else MEASUREMENT_SIGMA_MM.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from station.identify.problem import Problem
from station.identify.result import Result

MEASUREMENT_SIGMA_MM = 0.3
PASSES = 1


def initialise(kalman: object, problem: Problem, x0: np.ndarray,
               measurement_sigma_mm: float | None) -> None:
    """Set a filter's x, P, Q and R for `problem` from x0 (module docstring)."""
    kalman.x = np.array(x0, float)  # type: ignore[attr-defined]
    kalman.P = np.diag(problem.prior_sigma**2)  # type: ignore[attr-defined]
    kalman.Q = np.diag((1e-6 * problem.prior_sigma) ** 2)  # type: ignore[attr-defined]
    if measurement_sigma_mm is None:  # the MAP problem's length sigma, else the default
        measurement_sigma_mm = problem.length_sigma_mm or MEASUREMENT_SIGMA_MM
    kalman.R = np.array([[measurement_sigma_mm**2]])  # type: ignore[attr-defined]


def pass_rmse_mm(problem: Problem, x: np.ndarray) -> float:
    """The RMSE after a pass over the poses (the filters' history)."""
    return float(np.sqrt(np.mean(problem.residuals(x) ** 2)))


def run_passes(kalman: object, problem: Problem, passes: int,
               update: Callable[[int], None]) -> list[float]:
    """`passes` passes over the poses, one predict and one `update(pose)` each, P kept
    symmetric; the RMSE after each pass."""
    history: list[float] = []
    for _ in range(passes):
        for pose in range(problem.n_poses):
            kalman.predict()  # type: ignore[attr-defined]
            update(pose)
            kalman.P = 0.5 * (kalman.P + kalman.P.T)  # type: ignore[attr-defined]
        history.append(pass_rmse_mm(problem, kalman.x))  # type: ignore[attr-defined]
    return history


def close(problem: Problem, x: np.ndarray, sigma: np.ndarray, residuals_mm: np.ndarray,
          history: list[float], passes: int, started_s: float) -> Result:
    """The Result of `passes` passes over the poses."""
    return Result(
        x=x,
        sigma=sigma,
        residuals_mm=residuals_mm,
        history=history,
        elapsed_s=time.perf_counter() - started_s,
        status="converged",
        message=f"{passes} pass(es) over {problem.n_poses} poses",
        n_iterations=passes * problem.n_poses,
    )
