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

import time

import numpy as np
import scipy.optimize

from station.identify.problem import PopulationCost, Problem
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
    start = time.perf_counter()
    x0 = np.array(x0, float)
    scale = problem.prior_sigma
    cost = PopulationCost(problem)
    history: list[float] = []

    def evaluate(zs: np.ndarray) -> np.ndarray:
        # vectorized=True: zs is (k, S), one column per member.
        return cost.cost(x0 + zs.T * scale)

    def record(intermediate_result: scipy.optimize.OptimizeResult) -> None:
        history.append(float(np.sqrt(intermediate_result.fun / problem.n_poses)))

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
    x = x0 + solution.x * scale
    return Result(
        x=x,
        sigma=problem.sigma(x),
        residuals_mm=problem.residuals(x),
        history=history,
        elapsed_s=time.perf_counter() - start,
        status="converged" if solution.success else "max_iterations",
        message=f"{solution.nit} generations, {cost.n_evaluations} cost evaluations "
        f"({solution.message})",
        n_iterations=int(solution.nit),
    )
