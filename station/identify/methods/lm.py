"""`lm`: Levenberg-Marquardt with the analytic Jacobian (MINPACK via scipy).

Minimises 1/2 sum f_i(x)^2 (f the problem's objective: the cable residuals, or the
augmented MAP vector with a prior) with scipy.optimize.least_squares(method="lm", jac=analytic,
x_scale="jac") (More, "The Levenberg-Marquardt algorithm: implementation and theory",
1978). This is the paper's comparator M6, done by a well-kept implementation.
"""

from __future__ import annotations

import time

import numpy as np
import scipy.optimize

from station.identify.problem import Problem
from station.identify.result import Result


def estimate(problem: Problem, x0: np.ndarray, *, seed: int = 0) -> Result:
    del seed  # deterministic
    start = time.perf_counter()
    history: list[float] = []

    def objective(x: np.ndarray) -> np.ndarray:
        f = problem.objective(x)
        history.append(float(np.sqrt(np.mean(problem.residuals_of(f) ** 2))))
        return f

    solution = scipy.optimize.least_squares(
        objective,
        x0,
        jac=problem.objective_jacobian,
        method="lm",
        x_scale="jac",
        xtol=1e-12,
        ftol=1e-12,
    )
    elapsed = time.perf_counter() - start
    return Result(
        x=solution.x,
        sigma=problem.sigma(solution.x),
        residuals_mm=problem.residuals_of(solution.fun),
        history=history,
        elapsed_s=elapsed,
        status="converged" if solution.status > 0 else "failed",
        message=solution.message,
        n_iterations=int(solution.nfev),
        termination=f"scipy status {solution.status}",
    )
