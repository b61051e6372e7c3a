r"""`de`: differential evolution on the cable-length cost (the paper's M7).

Storn & Price, "Differential evolution - a simple and efficient heuristic for global
optimization over continuous spaces" (J. Global Optim. 1997), as implemented by
scipy.optimize.differential_evolution: strategy best1bin (mutant b + F (r1 - r2) from
the best member b, binomial crossover with probability CR), dithered F in [0.5, 1).
The search box is x0 +/- BOX prior sigmas, on the scaled parameters
z = (x - x0) / prior_sigma; x0 itself is put in the initial population, so the answer
is never worse than the start. `polish=False`: the answer is the DE result, not an LM
refinement of it. Each generation is costed in one vectorised call
(`vectorized=True`, `problem.PopulationCost`). Seeded through `rng`.

Settings: population 4 per parameter (88 members for 22 parameters), at most 40
generations, BOX = 3, tol = 0 (runs the generations it is given), Latin hypercube start.
"""

from __future__ import annotations

import numpy as np
import scipy.optimize

from station.identify.methods.population import SearchFrame
from station.identify.problem import Problem
from station.identify.result import Result

BOX = 3.0
POPSIZE = 4
MAX_GENERATIONS = 40


def estimate(
    problem: Problem,
    x0: np.ndarray,
    *,
    seed: int = 0,
    max_generations: int = MAX_GENERATIONS,
    popsize: int = POPSIZE,
    box: float = BOX,
) -> Result:
    frame = SearchFrame.open(problem, x0)
    cost = frame.cost
    history: list[float] = []

    def evaluate(zs: np.ndarray) -> np.ndarray:
        # vectorized=True: zs is (k, S), one column per member.
        return cost.cost(frame.x_of(zs.T))

    def record(intermediate_result: scipy.optimize.OptimizeResult) -> None:
        history.append(frame.rmse_mm(intermediate_result.fun))

    solution = scipy.optimize.differential_evolution(
        evaluate,
        [(-box, box)] * problem.n_free,
        strategy="best1bin",
        maxiter=max_generations,
        popsize=popsize,
        tol=0.0,
        rng=np.random.default_rng(seed),
        x0=np.zeros(problem.n_free),
        polish=False,
        vectorized=True,
        updating="deferred",
        callback=record,
    )
    return frame.close(frame.x_of(solution.x), history,
                       "converged" if solution.success else "max_iterations",
                       f"{solution.nit} generations, {cost.n_evaluations} cost evaluations "
                       f"({solution.message})", int(solution.nit))
