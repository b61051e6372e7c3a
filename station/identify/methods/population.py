"""What the population searches (`bas`, `pso`, `de`) share: the frame they search in and
the Result they close with.

They search z in prior sigmas around the start, x = x0 + z * sigma_prior (every
parameter on the scale of its plausible deviation), and score a population by its cost
(the sum of squared residuals, or the MAP cost: `problem.PopulationCost`); history is the
best cost as an RMSE, sqrt(f / N).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from station.identify.problem import PopulationCost, Problem
from station.identify.result import Result


@dataclass
class SearchFrame:
    """A population search on `problem` from `x0`: the scale, the cost, the clock."""

    problem: Problem
    x0: np.ndarray
    scale: np.ndarray
    cost: PopulationCost
    started_s: float = field(default_factory=time.perf_counter)

    @classmethod
    def open(cls, problem: Problem, x0: np.ndarray) -> SearchFrame:
        started = time.perf_counter()
        return cls(problem, np.array(x0, float), problem.prior_sigma, PopulationCost(problem),
                   started)

    def x_of(self, z: np.ndarray) -> np.ndarray:
        """The parameters of search coordinates z (prior sigmas from the start)."""
        return self.x0 + z * self.scale

    def rmse_mm(self, cost: float) -> float:
        """A cost as the RMSE of the cable lengths it stands for."""
        return float(np.sqrt(cost / self.problem.n_poses))

    def close(self, x: np.ndarray, history: list[float], status: str, message: str,
              n_iterations: int) -> Result:
        """The Result at x: the problem's sigma and residuals there, the time taken."""
        return Result(
            x=x,
            sigma=self.problem.sigma(x),
            residuals_mm=self.problem.residuals(x),
            history=history,
            elapsed_s=time.perf_counter() - self.started_s,
            status=status,
            message=message,
            n_iterations=n_iterations,
        )
