r"""Minimising a smooth function of a few bounded variables: projected Newton.

For the evidence's hyperparameters (`station.identify.discrepancy`: at most a handful of
logarithms, sigma_L, a factor per prior group, the discrepancy's amplitude and length
scale), whose value, gradient and Hessian come in closed form. Each iteration holds the
variables at a bound the gradient pushes against, takes the Newton step on the others
(with the curvature `parts` gives; where it is not positive definite, its `fallback`,
the Fisher information, which is), at most MAX_STEP long in any variable, projects it
back into the box and halves it until the value falls by Armijo's rule (Bertsekas,
"Projected Newton methods for optimization problems with simple constraints", SIAM J.
Control Optim. 20, 1982). The cap keeps the search in the basin of its start: the
evidence over a kernel's length scale can have more than one optimum, and an uncapped
step from a curvature far from the optimum's can jump to another one. It stops when the
projected gradient vanishes, Newton's predicted decrease falls to the rounding of f, or
a step no longer lowers f: a few iterations from a nearby start, each one Cholesky of
the function's own. numpy only (scipy.optimize's L-BFGS-B would cost its import, most
of a second at the command line).
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

GRADIENT_TOLERANCE = 1e-9  # the projected gradient's largest entry, per unit of max(1, |f|)
DECREMENT_TOLERANCE = 1e-11  # Newton's predicted decrease, g^T H^-1 g / 2, per max(1, |f|)
VALUE_RTOL = 1e-14  # a step that lowers f by less than this relative amount ends the search
MAX_ITERATIONS = 100
MAX_HALVINGS = 12
ARMIJO = 1e-4
MAX_STEP = 1.0  # the longest step in any variable (a logarithm: a factor e)

# parts(theta) -> (f, gradient, curvature, fallback curvature); f inf where undefined
Parts = Callable[[np.ndarray], tuple[float, np.ndarray, np.ndarray, np.ndarray]]


def minimise(parts: Parts, theta0: np.ndarray, bounds: list[tuple[float, float]]
             ) -> tuple[np.ndarray, float]:
    """(the minimiser of f over the box `bounds` from theta0, f there)."""
    low, high = (np.array(b, float) for b in zip(*bounds, strict=True))
    theta = np.clip(np.asarray(theta0, float), low, high)
    value, gradient, curvature, fallback = parts(theta)
    if not np.isfinite(value):
        raise ValueError("the start is outside the function's domain")
    for _ in range(MAX_ITERATIONS):
        held = ((theta <= low) & (gradient > 0)) | ((theta >= high) & (gradient < 0)) | (
            low == high)
        free = ~held
        if not free.any() or np.max(np.abs(gradient[free])) <= GRADIENT_TOLERANCE * max(
                1.0, abs(value)):
            break
        step = np.zeros_like(theta)
        step[free] = _newton_step(curvature, fallback, gradient, free)
        if -0.5 * float(gradient @ step) <= DECREMENT_TOLERANCE * max(1.0, abs(value)):
            break  # what is left to gain is below the rounding of f itself
        longest = np.max(np.abs(step))
        if longest > MAX_STEP:
            step *= MAX_STEP / longest
        found = _armijo(parts, theta, value, gradient, step, low, high)
        if found is None:
            break
        trial, trial_parts = found
        gain = value - trial_parts[0]
        theta, (value, gradient, curvature, fallback) = trial, trial_parts
        if gain <= VALUE_RTOL * max(1.0, abs(value)):
            break
    return theta, float(value)


def _newton_step(curvature: np.ndarray, fallback: np.ndarray, gradient: np.ndarray,
                 free: np.ndarray) -> np.ndarray:
    """-H^-1 g on the free variables, H the curvature if positive definite, else the
    fallback (a ridge added until it factors)."""
    g = gradient[free]
    for matrix in (curvature, fallback):
        h = matrix[np.ix_(free, free)]
        try:
            root = np.linalg.cholesky(h)
        except np.linalg.LinAlgError:
            continue
        return -np.linalg.solve(root.T, np.linalg.solve(root, g))
    h = fallback[np.ix_(free, free)]
    ridge = 1e-8 * max(float(np.max(np.abs(np.diag(h)))), 1.0)
    while True:
        try:
            root = np.linalg.cholesky(h + ridge * np.eye(h.shape[0]))
            return -np.linalg.solve(root.T, np.linalg.solve(root, g))
        except np.linalg.LinAlgError:
            ridge *= 10.0


def _armijo(parts: Parts, theta: np.ndarray, value: float, gradient: np.ndarray,
            step: np.ndarray, low: np.ndarray, high: np.ndarray
            ) -> tuple[np.ndarray, tuple[float, np.ndarray, np.ndarray, np.ndarray]] | None:
    """The first of theta + step, + step / 2, ... (projected into the box) that lowers f by
    Armijo's rule, with its parts; None when none does."""
    for _ in range(MAX_HALVINGS):
        trial = np.clip(theta + step, low, high)
        moved = trial - theta
        if not np.any(moved):
            return None
        found = parts(trial)
        if np.isfinite(found[0]) and found[0] <= value + ARMIJO * min(float(gradient @ moved),
                                                                      0.0):
            return trial, found
        step = step / 2.0
    return None
