r"""The MAP M-estimate: IRLS (`station.identify.robust`) around the identification problem.

With weights w_i on the poses the problem the estimators see becomes

    f(x) = [ sqrt(w) * r(x) / sigma_L ;  (x - m) / s ]

(without a prior: sqrt(w) * r(x)), i.e. only the measurement rows are weighted and the
prior rows stay as they are, so the fixed point of IRLS minimises

    sum_i rho(r_i / s) + 1/2 sum_j ((x_j - m_j) / s_j)^2

with rho Huber's, then Tukey's loss at the robust scale s: a MAP estimate with a robust
likelihood. The cable-length sigma_L that weighs the data against the prior is, at each
step, the one the plain MAP fit estimates, sigma_L^2 = RSS / (N - gamma), taken over the
inliers at the robust scale, the poses with |r| < REJECT_U s (s the normalised MAD):
the same figure as without gross errors, in the Huber phase too, whose weights keep
every pose (an RSS over all of them lets a large block inflate sigma_L, so that the
prior holds the fit where it explains neither the block nor the rest: issue 22 reports
sigma_L 1.84 mm and 1 pose flagged on a 1,042-pose real collection). (The robust
scale s itself as sigma_L, tried, let a fit with few poses to spare follow them more
closely and flag twice as many good poses: 40 synthetic poses, joints model, 17 against
8 over 10 sessions.)

The chosen method gives the start (the unweighted fit); each IRLS step is a warm-started
SLM (LM when the method is `lm`), the Gauss-Newton family IRLS is built on. A method with
a non-parametric correction (`rbf`) is not reweighted. `calibrate` uses the M-estimate to
find the outliers and then refits the poses it keeps (see its step 4).

With few poses per free parameter (fewer than REDUNDANCY_FOR_WINDOWS) a block of gross
errors bends the unweighted fit so far that the good poses' residuals rival the bad
ones' and IRLS, started there, finds nothing (virtual cell, 40 poses, 25 free
parameters, 6 consecutive poses off by 1 mm: the good poses' residual MAD 0.18 mm, none
flagged). Gross errors come in runs of consecutive poses, so a second start is tried:
of the fits that leave out one window of WINDOW_SHARE of the poses (every window, a
quarter of its width apart), the one whose residuals have the smallest MAD (a
least-trimmed-squares start restricted to contiguous windows; Rousseeuw & Leroy 1987,
ch. 4), from which the biweight runs at once (an MM-estimate: `robust.irls`'s
robust_start). Leaving out poses also lets a fit with so few to spare follow the rest
more closely (its residuals fall below the noise and the poses it predicts look off),
so the second M-estimate is kept only if the noise its kept poses show, corrected for
the parameters they spend (`kept_noise_mm`, from the leverages), is below WINDOW_GAIN
times the first M-estimate's scale, and it rejects a run of at least MIN_WINDOW_RUN
consecutive poses that, refitted without that run alone, miss by at least WINDOW_RUN_U
predictive sds (`_run_is_gross`): a gross block, not a fit that follows too few poses
too closely. Windows are
not tried when leaving one out, or what the second M-estimate keeps, would leave fewer
than MIN_SPARE_POSES poses beyond the free parameters.
"""

from __future__ import annotations

import time

import numpy as np

from station.identify.methods import get_estimator
from station.identify.problem import Problem
from station.identify.result import Result
from station.identify.robust import (
    REJECT_U,
    SCALE_FLOOR_MM,
    RobustFit,
    blocks,
    inlier_sigma,
    irls,
    mad_scale,
)
from station.identify.settings import Loss, Method


class WeightedProblem(Problem):
    """`problem` with the residual of pose i multiplied by sqrt(weights[i])."""

    def __init__(self, problem: Problem, weights: np.ndarray) -> None:  # noqa: D107
        self.__dict__.update(problem.__dict__)
        self.weights = np.asarray(weights, float)
        self._root = np.sqrt(self.weights)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        return self._root * super().residuals(x)

    def residuals_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, jac = super().residuals_and_jacobian(x)
        return self._root * r, self._root[:, None] * jac

    def residuals_batch(self, xs: np.ndarray) -> np.ndarray:
        return super().residuals_batch(xs) * self._root

    def pose_prediction_batch(self, xs: np.ndarray, pose: int) -> np.ndarray:
        raise NotImplementedError("the filters are not reweighted (IRLS steps are SLM or LM)")


def _with_sigma(problem: Problem, sigma_mm: float) -> Problem:
    if getattr(problem, "has_prior", False):
        return problem.with_length_sigma(sigma_mm)
    return problem


def _fitted_parameters(problem: Problem, x: np.ndarray) -> int:
    """Parameters the data fit: the effective number with a prior, else all free ones."""
    if getattr(problem, "has_prior", False):
        return int(round(problem.effective_parameters(x)))
    return problem.n_free


REDUNDANCY_FOR_WINDOWS = 3.0  # poses per free parameter below which windows are tried
WINDOW_SHARE = 0.2  # of the poses, left out by each window
WINDOW_GAIN = 0.5  # the window's M-estimate is kept when its scale is below this x the first's
MIN_WINDOW_RUN = 3  # and it rejects a run of at least this many consecutive poses
WINDOW_RUN_U = REJECT_U  # whose median |residual| / predictive sd is at least this
MIN_SPARE_POSES = 5  # poses beyond the free parameters a window's fit must keep
SIGMA_ROUNDS = 3  # sigma_L re-estimations when a run is refitted without it


def window_start(problem: Problem, start: Result, method: Method, seed: int = 0
                 ) -> tuple[Result, tuple[int, int]] | None:
    """The second start (module docstring) and its window (first, last row), or None when
    the poses are enough for the unweighted fit's start."""
    n = problem.n_poses
    width = max(int(round(WINDOW_SHARE * n)), 2)
    if (n >= REDUNDANCY_FOR_WINDOWS * problem.n_free  # the model's freedom, not the prior's
            or n - width < problem.n_free + MIN_SPARE_POSES):  # too few left to judge by
        return None
    inner = get_estimator(Method(method).gauss_newton_stage,
                          warm=getattr(problem, "has_prior", False))
    best = None
    for first in range(0, n - width + 1, max(width // 4, 1)):
        weights = np.ones(n)
        weights[first:first + width] = 0.0
        candidate = inner(WeightedProblem(problem, weights), start.x, seed=seed)
        scale = mad_scale(problem.residuals(candidate.x))
        if best is None or scale < best[0]:
            best = (scale, candidate, (first, first + width - 1))
    return None if best is None else (best[1], best[2])


def kept_noise_mm(weighted: Problem, x: np.ndarray, residuals_mm: np.ndarray,
                  kept: np.ndarray) -> float:
    """The noise the kept poses show, sqrt(RSS / (m - gamma)) over the m kept poses, gamma
    the sum of their leverages h_ii in the (weighted, MAP) problem's objective at x (the
    parameters they spend), where a robust scale of the residuals themselves falls below
    the noise when few poses are spare."""
    jac = weighted.objective_and_jacobian(x)[1]
    q = np.linalg.qr(jac)[0]
    leverage = np.sum(q[: weighted.n_poses] ** 2, axis=1)
    r = residuals_mm[kept]
    return float(np.sqrt(np.sum(r**2) / max(r.size - leverage[kept].sum(), 1.0)))


def prediction_t(problem: Problem, weighted: Problem, x: np.ndarray, noise_mm: float,
                 rows: np.ndarray) -> np.ndarray:
    """Residuals of `rows` (weight 0 in `weighted`: predicted, not fitted) in units of
    their predictive sd, sqrt(noise^2 + j Sigma j^T), Sigma the posterior covariance of x
    from the kept poses (`Problem.sigma`'s): a fit that spends nearly all its poses
    predicts the others loosely, and their misses are then no evidence of a gross
    error."""
    jac_f = weighted.objective_and_jacobian(x)[1]
    covariance = np.linalg.pinv(jac_f.T @ jac_f)
    if not getattr(weighted, "has_prior", False):
        covariance = covariance * noise_mm**2
    residuals, jac = problem.residuals_and_jacobian(x)
    j = jac[rows]
    spread = np.einsum("ij,jk,ik->i", j, covariance, j)
    return residuals[rows] / np.sqrt(noise_mm**2 + np.clip(spread, 0.0, None))


def robust_estimate(
    problem: Problem, start: Result, method: Method, loss: Loss, seed: int = 0, *,
    estimate_sigma: bool = True,
) -> tuple[Problem, Result, RobustFit]:
    """IRLS from the unweighted fit `start` of `problem`, and with few poses per
    parameter from a window start too (module docstring). Returns the weighted problem of
    the last step, its result, and the weights and outliers. estimate_sigma False keeps a
    MAP problem's configured sigma_L."""
    clock = time.perf_counter()
    chosen = _irls(problem, start, method, loss, seed, estimate_sigma, robust_start=False)
    loss = Loss(loss)
    second = window_start(problem, start, method, seed) if loss is Loss.TUKEY else None
    if second is not None:
        begun, window = second
        other = _irls(problem, begun, method, loss, seed, estimate_sigma, robust_start=True)
        flagged = np.zeros(problem.n_poses, bool)
        flagged[other[2].outliers] = True
        honest = kept_noise_mm(other[0], other[1].x, problem.residuals(other[1].x), ~flagged)
        enough = (~flagged).sum() >= problem.n_free + MIN_SPARE_POSES
        if (enough and honest < WINDOW_GAIN * chosen[2].scale_mm
                and any(_run_is_gross(problem, other[1].x, run, method, seed)
                        for run in blocks(flagged, MIN_WINDOW_RUN))):
            other[1].message = (f"{start.message}; IRLS also from the fit without rows "
                                f"{window[0]}-{window[1]}, kept: {other[1].message}")
            chosen = other
    chosen[1].elapsed_s = start.elapsed_s + time.perf_counter() - clock
    return chosen


def robust_from(problem: Problem, x: np.ndarray, method: Method, loss: Loss, seed: int = 0, *,
                estimate_sigma: bool = True) -> tuple[Problem, Result, RobustFit]:
    """IRLS of `problem` from the parameters x of a fit that did not see its outliers (the
    model fitted to the poses a first screening kept): the biweight at once, as from a
    window start (an MM-estimate), so a block the first screening found stays out even
    where a more flexible model could bend towards it."""
    residuals = problem.residuals(x)
    start = Result(np.asarray(x, float), np.full(problem.n_free, np.nan), residuals,
                   message="the fit of the poses a first screening kept")
    clock = time.perf_counter()
    found = _irls(problem, start, method, loss, seed, estimate_sigma,
                  robust_start=Loss(loss) is Loss.TUKEY)
    found[1].elapsed_s = time.perf_counter() - clock
    return found


def _run_is_gross(problem: Problem, x: np.ndarray, run: tuple[int, int], method: Method,
                  seed: int) -> bool:
    """Whether the poses of `run` (first, last row) are gross errors: refitted without
    them alone (every other pose at weight 1, sigma_L re-estimated as the plain MAP fit
    does, RSS / (N - gamma)), their median |residual| is at least WINDOW_RUN_U predictive
    sds (`prediction_t`). Not the biweight's own pick of the worst poses, whose kept rest
    looks quieter than the noise."""
    rows = np.arange(run[0], run[1] + 1)
    weights = np.ones(problem.n_poses)
    weights[rows] = 0.0
    kept = weights > 0
    inner = get_estimator(Method(method).gauss_newton_stage,
                          warm=getattr(problem, "has_prior", False))
    scaled, noise = problem, SCALE_FLOOR_MM
    for _ in range(SIGMA_ROUNDS):
        weighted = WeightedProblem(scaled, weights)
        x = inner(weighted, x, seed=seed).x
        noise = max(kept_noise_mm(weighted, x, problem.residuals(x), kept), SCALE_FLOOR_MM)
        scaled = _with_sigma(problem, noise)
    t = prediction_t(problem, WeightedProblem(scaled, weights), x, noise, rows)
    return bool(np.median(np.abs(t)) >= WINDOW_RUN_U)


def _irls(problem: Problem, start: Result, method: Method, loss: Loss, seed: int,
          estimate_sigma: bool, *, robust_start: bool) -> tuple[Problem, Result, RobustFit]:
    """IRLS from `start` (a weighted or unweighted fit of `problem`)."""
    inner = get_estimator(Method(method).gauss_newton_stage,
                          warm=getattr(problem, "has_prior", False))
    residuals = problem.residuals(start.x)
    gamma = _fitted_parameters(problem, start.x)
    state = {"problem": problem, "result": start, "residuals": residuals}

    def fit(weights: np.ndarray, scale_mm: float) -> np.ndarray:
        scaled = problem
        if estimate_sigma:  # from the inliers at the robust scale (module doc)
            scaled = _with_sigma(problem, inlier_sigma(state["residuals"], scale_mm, gamma))
        weighted = WeightedProblem(scaled, weights)
        result = inner(weighted, state["result"].x, seed=seed)
        state["problem"], state["result"] = weighted, result
        state["residuals"] = problem.residuals(result.x)
        return state["residuals"]

    found = irls(fit, residuals, loss, n_parameters=gamma, robust_start=robust_start)
    result = state["result"]
    if result is not start:
        result.history = start.history + result.history
        result.message = (f"{start.message}; then {found.iterations} IRLS steps ({loss}, "
                          f"scale {found.scale_mm:.4g} mm): {result.message}")
    return state["problem"], result, found
