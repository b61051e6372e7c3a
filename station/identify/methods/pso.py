r"""`pso`: particle swarm optimisation of the cable-length cost (the paper's M4).

Kennedy & Eberhart, "Particle swarm optimization" (ICNN 1995), with the inertia weight of
Shi & Eberhart, "A modified particle swarm optimizer" (1998). Each particle j has a
position z_j and velocity v_j; with p_j its best position so far and g the swarm's best,

    v_j <- w v_j + c1 r1 (p_j - z_j) + c2 r2 (g - z_j),    z_j <- z_j + v_j,

r1, r2 ~ U(0, 1) per coordinate, w falling linearly from W_START to W_END. The search
runs on the scaled parameters z = (x - x0) / prior_sigma inside the box |z| <= BOX
(positions clipped, velocities limited to V_MAX_FRACTION of the box width). The swarm is
seeded with x0 itself as one particle, so the result is never worse than the start.
Cost f = sum of squared residuals; every iteration evaluates the whole swarm in one
vectorised forward-kinematics pass (`Problem.residuals_batch`). Seeded: the same seed gives
the same answer.

Settings: 30 particles, 150 iterations (4,530 cost evaluations), c1 = c2 = 1.5,
w 0.9 -> 0.4, BOX = 3 prior sigmas.
"""

from __future__ import annotations

import numpy as np

from station.identify.methods.population import SearchFrame
from station.identify.problem import Problem
from station.identify.result import Result

N_PARTICLES = 30
MAX_ITERATIONS = 150
C_COGNITIVE = 1.5
C_SOCIAL = 1.5
W_START, W_END = 0.9, 0.4
BOX = 3.0
V_MAX_FRACTION = 0.2


def estimate(
    problem: Problem,
    x0: np.ndarray,
    *,
    seed: int = 0,
    n_particles: int = N_PARTICLES,
    max_iterations: int = MAX_ITERATIONS,
    box: float = BOX,
) -> Result:
    frame = SearchFrame.open(problem, x0)
    rng = np.random.default_rng(seed)
    cost = frame.cost
    k = problem.n_free

    def evaluate(z: np.ndarray) -> np.ndarray:
        return cost.cost(frame.x_of(z))

    z = rng.uniform(-box, box, (n_particles, k))
    z[0] = 0.0  # x0 is a particle
    v_max = V_MAX_FRACTION * 2 * box
    v = rng.uniform(-v_max, v_max, (n_particles, k))
    f = evaluate(z)
    best_z, best_f = z.copy(), f.copy()
    g = int(np.argmin(best_f))
    history = [frame.rmse_mm(best_f[g])]
    for iteration in range(max_iterations):
        w = W_START + (W_END - W_START) * iteration / max(1, max_iterations - 1)
        r1, r2 = rng.random((2, n_particles, k))
        v = w * v + C_COGNITIVE * r1 * (best_z - z) + C_SOCIAL * r2 * (best_z[g] - z)
        v = np.clip(v, -v_max, v_max)
        z = np.clip(z + v, -box, box)
        f = evaluate(z)
        better = f < best_f
        best_z[better], best_f[better] = z[better], f[better]
        g = int(np.argmin(best_f))
        history.append(frame.rmse_mm(best_f[g]))
    return frame.close(frame.x_of(best_z[g]), history, "max_iterations",
                       f"{n_particles} particles, {max_iterations} iterations "
                       f"({cost.n_evaluations} cost evaluations)", max_iterations)
