"""`ukf-slm`: the paper's method M9 and the station's default.

The UKF pass gives a robust first estimate from the prior (it never diverges on a
poor start, as it weighs each pose against the prior covariance); SLM then converges to
the least-squares optimum from there. Elapsed time and history cover both stages.
"""

from __future__ import annotations

import time

import numpy as np

from station.identify.methods import slm, ukf
from station.identify.problem import Problem
from station.identify.result import Result


def estimate(problem: Problem, x0: np.ndarray, *, seed: int = 0) -> Result:
    start = time.perf_counter()
    first = ukf.estimate(problem, x0, seed=seed)
    second = slm.estimate(problem, first.x, seed=seed)
    second.history = first.history + second.history
    second.elapsed_s = time.perf_counter() - start
    second.message = f"UKF ({first.message}), then SLM ({second.message})"
    second.n_iterations += first.n_iterations
    return second
