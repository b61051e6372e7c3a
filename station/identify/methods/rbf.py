r"""`rbf`: radial basis function compensation of the residual error (the paper's M5).

No kinematic parameter changes (Result.x = x0, the "before" fit: nominal kinematics with
the anchor and cable zero fitted). Instead the length error left by that model is learnt
as a function of the joint angles and added to every prediction:

    c(q) ~ -r_0(q),    r_0 = L_model(x0) - L_measured,    L = L_model(q; x0) + c(q),

with a thin-plate-spline RBF interpolant plus a linear polynomial over q in degrees
(scipy.interpolate.RBFInterpolator; Buhmann, "Radial Basis Functions", 2003). The
thin-plate spline needs no shape parameter epsilon; the smoothing s is chosen by
internal 5-fold cross-validation (seeded) over a log grid, because s = 0 would
interpolate the measurement noise exactly (in-sample error 0, useless off the poses).
The correction is returned as `Result.correction` (station.model.correction), which
the calibration JSON stores and `station evaluate` applies.
"""

from __future__ import annotations

import time

import numpy as np

from station.identify.problem import Problem
from station.identify.result import Result
from station.model.correction import RBFCorrection

KERNEL = "thin_plate_spline"
DEGREE = 1
SMOOTHING_GRID = tuple(float(s) for s in np.logspace(-2, 5, 15))
INNER_FOLDS = 5


def choose_smoothing(
    joints_deg: np.ndarray, target_mm: np.ndarray, seed: int, folds: int = INNER_FOLDS
) -> tuple[float, list[float]]:
    """The grid smoothing with the lowest k-fold CV RMSE, and the CV RMSE of each."""
    n = target_mm.size
    order = np.random.default_rng(seed).permutation(n)
    splits = np.array_split(order, min(folds, n))
    scores = []
    for smoothing in SMOOTHING_GRID:
        held_out = np.empty(n)
        for fold in splits:
            train = np.setdiff1d(order, fold)
            correction = RBFCorrection(
                joints_deg[train], target_mm[train], KERNEL, smoothing, None, DEGREE
            )
            held_out[fold] = correction.predict_mm(joints_deg[fold]) - target_mm[fold]
        scores.append(float(np.sqrt(np.mean(held_out**2))))
    return SMOOTHING_GRID[int(np.argmin(scores))], scores


def estimate(problem: Problem, x0: np.ndarray, *, seed: int = 0) -> Result:
    start = time.perf_counter()
    x0 = np.array(x0, float)
    joints_deg = np.degrees(problem.model.q_rad)
    r0 = problem.residuals(x0)
    target = -r0
    smoothing, scores = choose_smoothing(joints_deg, target, seed)
    correction = RBFCorrection(joints_deg, target, KERNEL, smoothing, None, DEGREE)
    residuals = r0 + correction.predict_mm(joints_deg)
    return Result(
        x=x0,
        sigma=problem.sigma(x0),
        residuals_mm=residuals,
        history=[float(np.sqrt(np.mean(r0**2))), float(np.sqrt(np.mean(residuals**2)))],
        elapsed_s=time.perf_counter() - start,
        status="converged",
        message=f"{KERNEL} RBF over joint angles, smoothing {smoothing:.3g} by "
        f"{INNER_FOLDS}-fold CV (CV RMSE {min(scores):.3f} mm)",
        n_iterations=1,
        correction=correction,
    )
