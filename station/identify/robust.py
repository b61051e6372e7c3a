r"""Robust (M-estimator) fitting by iteratively reweighted least squares, outliers and blocks.

An M-estimate minimises sum_i rho(r_i / s) over the parameters instead of sum_i r_i^2
(Huber, "Robust Statistics", 1981; Holland & Welsch, "Robust regression using
iteratively reweighted least-squares", 1977). Its normal equations are those of a
weighted least-squares problem with w_i = psi(u_i) / u_i, u_i = r_i / s, so it is solved
by alternating a weighted fit and new weights (IRLS):

    Huber     w(u) = min(1, k / |u|)                    k = 1.345
    Tukey     w(u) = (1 - (u / c)^2)^2 for |u| < c, 0    c = 4.685

(both tuned for 95 % efficiency at Gaussian noise). The scale s is the normalised median
absolute deviation of the current residuals, 1.4826 median|r - median(r)| (breakdown
point 50 %), re-estimated at every iteration and never below SCALE_FLOOR_MM, the size
below which no cable reading is resolved.

The biweight redescends: a gross error gets weight 0, but its objective is not convex, so
IRLS first runs Huber's convex loss to convergence (a start that no longer depends on the
least-squares fit the gross errors pulled), then the biweight from there (as Maronna,
Martin & Yohai, "Robust Statistics", 2006, sec. 4.4 and 5.7 recommend).

Outliers are the rows whose final |u| reaches REJECT_U (= c: the biweight's weight is 0
there), with no cap on their number. Runs of at least MIN_BLOCK_ROWS consecutive
outliers are reported as blocks (first and last row): in a collection a run of bad poses
usually means the set-up changed (a slipped hook, a moved anchor).

`irls` is independent of the model: it gets a function that fits with given weights (and
the current scale, the noise sigma a MAP fit weighs the data with) and returns the
residuals. A MAP fit keeps its prior rows unweighted: the weights multiply
only the measurement rows.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from station.identify.settings import Loss
from station.model.calibration_report import LARGE_OUTLIER_SHARE, CalibrationReport, Finding

LOSSES: tuple[str, ...] = tuple(loss.value for loss in Loss)

# 1 / Phi^-1(3/4): the MAD of normal errors times this is their sigma (scipy.stats'
# median_abs_deviation(scale="normal"); scipy.stats is not imported for it: its import
# costs more than a whole identification at the command line)
MAD_TO_SIGMA = 1.482602218505602
HUBER_K = 1.345
TUKEY_C = 4.685
REJECT_U = TUKEY_C
SCALE_FLOOR_MM = 1e-3
MIN_BLOCK_ROWS = 2
MAX_ITERATIONS = 30  # per phase
WEIGHT_TOLERANCE = 1e-3  # stop when no weight changes by more than this


def mad_scale(residuals_mm: np.ndarray, n_parameters: int = 0,
              floor_mm: float = SCALE_FLOOR_MM) -> float:
    """Normalised MAD 1.4826 median|r - median(r)| of the residuals, times sqrt(n / (n - p))
    for the p fitted parameters (residuals of a fit are smaller than the errors), at
    least `floor_mm`."""
    r = np.asarray(residuals_mm, float)
    mad = MAD_TO_SIGMA * float(np.median(np.abs(r - np.median(r))))
    if 0 < n_parameters < r.size:
        mad *= np.sqrt(r.size / (r.size - n_parameters))
    return max(mad, floor_mm)


def inlier_sigma(residuals_mm: np.ndarray, scale_mm: float, n_parameters: float = 0.0,
                 floor_mm: float = SCALE_FLOOR_MM) -> float:
    """sqrt(RSS / (m - p)) over the m inliers at the robust scale, |r| < REJECT_U s: the
    noise of the poses a biweight would keep, whatever the outliers' size (their RMS
    would count them), at least `floor_mm`."""
    r = np.asarray(residuals_mm, float)
    kept = r[np.abs(r) < REJECT_U * scale_mm]
    return max(float(np.sqrt(np.sum(kept**2) / max(kept.size - n_parameters, 1.0))), floor_mm)


def huber_weights(u: np.ndarray, k: float = HUBER_K) -> np.ndarray:
    """IRLS weights psi(u)/u of Huber's loss: 1 inside |u| <= k, k/|u| outside."""
    a = np.abs(np.asarray(u, float))
    return np.where(a <= k, 1.0, k / np.maximum(a, 1e-300))


def tukey_weights(u: np.ndarray, c: float = TUKEY_C) -> np.ndarray:
    """IRLS weights psi(u)/u of Tukey's biweight: (1 - (u/c)^2)^2 inside |u| < c, else 0."""
    t = np.asarray(u, float) / c
    return np.where(np.abs(t) < 1.0, (1.0 - t**2) ** 2, 0.0)


def weights(residuals_mm: np.ndarray, loss: Loss, scale_mm: float) -> np.ndarray:
    """The IRLS weights of `loss` for residuals at scale `scale_mm` (linear: all 1)."""
    u = np.asarray(residuals_mm, float) / scale_mm
    loss = Loss(loss)
    if loss is Loss.HUBER:
        return huber_weights(u)
    if loss is Loss.TUKEY:
        return tukey_weights(u)
    return np.ones_like(u)


def blocks(flagged: np.ndarray, min_rows: int = MIN_BLOCK_ROWS) -> list[tuple[int, int]]:
    """(first, last) row of every run of at least `min_rows` consecutive True entries."""
    mask = np.asarray(flagged, bool)
    edges = np.diff(np.r_[0, mask.astype(np.int8), 0])
    starts = np.flatnonzero(edges == 1)
    ends = np.flatnonzero(edges == -1) - 1
    return [(int(a), int(b)) for a, b in zip(starts, ends, strict=True) if b - a + 1 >= min_rows]


@dataclass
class RobustFit:
    """What IRLS ended with. residuals_mm are those of the last weighted fit."""

    loss: Loss
    weights: np.ndarray
    residuals_mm: np.ndarray
    scale_mm: float
    outliers: np.ndarray  # row indices with |r / scale| >= REJECT_U
    iterations: int
    converged: bool
    history_scale_mm: list[float] = field(default_factory=list)

    @property
    def outlier_share(self) -> float:
        return float(self.outliers.size / max(self.residuals_mm.size, 1))

    @property
    def blocks(self) -> list[tuple[int, int]]:
        flagged = np.zeros(self.residuals_mm.size, bool)
        flagged[self.outliers] = True
        return blocks(flagged)

    def settings_json(self) -> dict:
        """The `robust` entry of a calibration: how the weights were found."""
        return {
            "loss": self.loss.value,
            "huber_k": HUBER_K,
            "tukey_c": TUKEY_C,
            "reject_u": REJECT_U,
            "scale": "normalised MAD of the residuals, re-estimated each iteration",
            "scale_mm": self.scale_mm,
            "scale_floor_mm": SCALE_FLOOR_MM,
            "iterations": self.iterations,
            "converged": self.converged,
            "min_block_rows": MIN_BLOCK_ROWS,
        }


def outliers_of(residuals_mm: np.ndarray, scale_mm: float) -> np.ndarray:
    """Rows whose standardised residual |r / scale| reaches REJECT_U."""
    return np.flatnonzero(np.abs(np.asarray(residuals_mm, float)) / scale_mm >= REJECT_U)


def irls(
    fit: Callable[[np.ndarray, float], np.ndarray],
    residuals_mm: np.ndarray,
    loss: Loss = Loss.TUKEY,
    *,
    n_parameters: int = 0,
    max_iterations: int = MAX_ITERATIONS,
    tolerance: float = WEIGHT_TOLERANCE,
    robust_start: bool = False,
) -> RobustFit:
    """M-estimate by IRLS (see the module docstring).

    fit(weights, scale_mm) -> residuals: refit with per-row weights (multiplying squared
        residuals) at the current scale and return the new unweighted residuals, mm.
    residuals_mm: residuals of the unweighted fit to start from.
    n_parameters: parameters fitted to the rows (the scale's degrees-of-freedom correction).
    loss "linear" returns at once (weights 1, the outliers by the same rule, not excluded).
    robust_start: residuals_mm are those of a high-breakdown start (not pulled by the gross
        errors): the biweight runs from there at once, without Huber's phase, whose
        bounded but non-zero weights let a block bend a fit with few poses per parameter
        back towards it (an MM-estimate; Maronna, Martin & Yohai 2006, sec. 5.5).
    """
    r = np.asarray(residuals_mm, float)
    history = [mad_scale(r, n_parameters)]
    loss = Loss(loss)
    if not loss.is_robust:
        return RobustFit(loss, np.ones_like(r), r, history[0], outliers_of(r, history[0]),
                         0, True, history)
    phases = [Loss.HUBER, Loss.TUKEY] if loss is Loss.TUKEY else [Loss.HUBER]
    if robust_start and loss is Loss.TUKEY:
        phases = [Loss.TUKEY]
    total = 0
    converged = True
    w = np.ones_like(r)
    for phase in phases:
        w = weights(r, phase, history[-1])
        phase_converged = False
        for _ in range(max_iterations):
            r = np.asarray(fit(w, history[-1]), float)
            total += 1
            history.append(mad_scale(r, n_parameters))
            new = weights(r, phase, history[-1])
            change = float(np.max(np.abs(new - w)))
            w = new
            if change <= tolerance:
                phase_converged = True
                break
        converged = converged and phase_converged
    scale = history[-1]
    return RobustFit(loss, w, r, scale, outliers_of(r, scale), total, converged, history)


def weighted_lstsq(design: np.ndarray, target: np.ndarray, w: np.ndarray) -> np.ndarray:
    """Coefficients b minimising sum w_i (design_i b - target_i)^2 (numpy lstsq)."""
    root = np.sqrt(np.asarray(w, float))
    b, *_ = np.linalg.lstsq(design * root[:, None], target * root, rcond=None)
    return b


def screening(outliers: np.ndarray, n_poses: int, loss: Loss,
              fit: RobustFit | None, *, excluded: bool = True) -> CalibrationReport:
    """The calibration report's `outlier_share`, `outlier_blocks`, `robust` and `warnings`
    for the poses flagged; `excluded` False: they were kept in the fit (--keep-outliers),
    listed under `outliers_kept`."""
    flagged = np.zeros(n_poses, bool)
    flagged[np.asarray(outliers, int)] = True
    share = float(flagged.mean()) if n_poses else 0.0
    found = blocks(flagged)
    warnings = []
    if share > LARGE_OUTLIER_SHARE:
        warnings.append(Finding.many_outliers(share))
    if found:
        warnings.append(Finding.outlier_blocks(found))
    report = CalibrationReport(
        outlier_share=share, outlier_blocks=found,
        robust=fit.settings_json() if fit is not None else {"loss": loss.value},
        warnings=warnings)
    if not excluded:
        report.outliers_kept = [int(i) for i in np.flatnonzero(flagged)]
        if flagged.any():
            warnings.append(Finding.outliers_kept(int(flagged.sum())))
    return report


def rule_text(loss: Loss | str) -> str:
    """How outliers are found and treated under `loss`, in words (certificates, reports)."""
    loss = Loss(loss)
    rule = (f"|r| / s >= {REJECT_U:g} with s the normalised MAD of the residuals "
            f"(1.4826 median|r - median r|, corrected for the fitted parameters), no cap")
    if not loss.is_robust:
        return f"{rule}; flagged poses excluded and the least-squares fit rerun"
    return (f"{rule}, at the end of IRLS ({loss} loss: Huber k = {HUBER_K:g}"
            + (f", then Tukey's biweight c = {TUKEY_C:g}" if loss is Loss.TUKEY else "")
            + "); flagged poses have weight 0 in the fit")
