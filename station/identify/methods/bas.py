r"""`bas`: beetle antennae search on the cable-length cost (the paper's M2).

Jiang & Li, "BAS: Beetle antennae search algorithm for optimization problems" (2017).
The beetle at z draws a random unit direction b, smells the cost f at its two antennae
z_r = z + d b and z_l = z - d b, and steps towards the better one:

    z <- z + delta b sign(f(z_l) - f(z_r)),

then the antenna length d and the step delta shrink geometrically. The search runs on
the scaled parameters z = (x - x0) / prior_sigma, from z = 0 (the start x0); f is the
sum of squared residuals. As in the reference implementation the best point smelt is
the answer (the beetle itself may step uphill); the points costed are the antennae, both
in one vectorised call (`problem.PopulationCost`), so an iteration costs one call. Seeded.

Settings: 1,000 iterations, delta from 0.5 to 0.005 prior sigmas (geometric decay),
d = delta (an antenna as long as a step), b ~ N(0, I) normalised.
"""

from __future__ import annotations

import numpy as np

from station.identify.methods.population import SearchFrame
from station.identify.problem import Problem
from station.identify.result import Result

MAX_ITERATIONS = 1000
STEP_START, STEP_END = 0.5, 0.005
ANTENNA_TO_STEP = 1.0


def estimate(
    problem: Problem,
    x0: np.ndarray,
    *,
    seed: int = 0,
    max_iterations: int = MAX_ITERATIONS,
    step_start: float = STEP_START,
    step_end: float = STEP_END,
) -> Result:
    frame = SearchFrame.open(problem, x0)
    rng = np.random.default_rng(seed)
    cost = frame.cost
    k = problem.n_free
    decay = (step_end / step_start) ** (1.0 / max(1, max_iterations - 1))
    step = step_start
    z = np.zeros(k)
    best_z, best_f = z.copy(), float(cost.cost(frame.x0[None])[0])
    history = [frame.rmse_mm(best_f)]
    for _ in range(max_iterations):
        b = rng.standard_normal(k)
        b /= np.linalg.norm(b)
        d = ANTENNA_TO_STEP * step
        antennae = np.stack([z + d * b, z - d * b])  # right, left
        f_r, f_l = cost.cost(frame.x_of(antennae))
        z = z + step * b * np.sign(f_l - f_r)
        for candidate, value in ((antennae[0], f_r), (antennae[1], f_l)):
            if value < best_f:
                best_z, best_f = candidate.copy(), float(value)
        step *= decay
        history.append(frame.rmse_mm(best_f))
    return frame.close(frame.x_of(best_z), history, "max_iterations",
                       f"{max_iterations} iterations ({cost.n_evaluations} cost evaluations)",
                       max_iterations)
