"""The identification front end: validate, fit "before", choose the free parameters,
dispatch to an estimator, screen outliers, cross-validate. Every method goes through here.

Steps (figures in mm):
1. "Before": nominal kinematics, only the cable anchor P0 and cable zero l0 fitted. The
   start comes from the linear form of |P_i - P0| = L_i - l0:
   L_i^2 - |P_i|^2 = -2 P_i.P0 + 2 l0 L_i + (|P0|^2 - l0^2), then LM (`slm`) on (P0, l0).
2. Free parameters. `--prior tolerance` (default, MAP; `station.identify.prior`): all
   but the six exact gauge freedoms, fixed by convention. `--prior none` (the paper's
   unregularised least squares): the base set, `identifiability.base_parameters` on the
   joints model's Jacobian at "before" (for both models; see `_base_set`).
3. The chosen estimator on the free parameters, from "before". With the prior, the
   cable-length sigma sigma_L that weighs the data against the prior is configured or
   estimated: sigma_L^2 = RSS / (N - gamma), gamma the effective number of parameters
   the data fit (`Problem.effective_parameters`), iterated to a fixed point (MacKay,
   "Bayesian interpolation", Neural Computation 1992), each round warm-started. Without
   the prior the base set is re-decided at the estimate (keeping what is free); if it
   grew, the estimator runs again from there on the larger set.
0. Drift: with reference-pose visits in the data, the cable zero's drift over the
   collection is fitted from them and removed from every pose (`station.identify.drift`);
   after step 4 its shape is fitted jointly with the kinematics on every kept pose
   (`_joint_drift_fit`), and the corrected poses are those of that fit.
4. Outliers (`loss` tukey, the default, or huber): IRLS from the fit of step 3 gives the
   MAP M-estimate of `station.identify.robust_fit` (Huber then Tukey weights at the MAD
   scale, the prior rows unweighted); the outliers are the poses its final weights
   reject, with no cap, and runs of them are reported as blocks. The calibration is then
   steps 1-3 on the poses it keeps: a reweighting with weights 0 and 1 (Rousseeuw &
   Leroy, "Robust Regression and Outlier Detection", 1987, ch. 1.2), fully efficient on
   the good poses and the plain fit itself when none is rejected. With `loss` linear (the
   paper's) the same rule flags poses of the fit of step 3. Never silent.
5. k-fold cross-validation (seeded): fit (1, 3) on k-1 folds with the full data's base
   set, predict the held-out fold with the training fold's parameters, anchor and cable
   zero; the pooled held-out residuals give the `cv` figures.
"""

from __future__ import annotations

import datetime as dt
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from station.errors import StationError
from station.identify import drift as drift_fit
from station.identify import gauss_newton_stage, get_estimator, robust
from station.identify.drift import DriftFit, remove_drift
from station.identify.identifiability import base_parameters
from station.identify.metrics import length_metrics
from station.identify.prior import (
    PRIORS,
    GeometrySigma,
    determined,
    gauge_fixed,
    gauge_held,
    tolerance_sigma,
)
from station.identify.problem import OffsetProblem, Problem, Repeats
from station.identify.result import Result
from station.identify.robust_fit import robust_estimate
from station.inputs.poses import check_pose_count
from station.model.calibration import Calibration
from station.model.data import PoseData, validate
from station.model.envelope import Envelope
from station.model.held import Held, HoldCause
from station.model.measurement import CableModel, ModelKind
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout
from station.robots import load_robot

NUISANCE = np.r_[np.arange(24, 27), CABLE_ZERO]  # anchor and cable zero: fitted "before"

# Estimating sigma_L: start, floor, and the fixed point's relative tolerance and rounds.
DRIFT_PRIOR_SIGMA_MM = 100.0  # MAP prior of the drift's shape coefficients: flat in effect
WARM_UP_SEARCH = 3.0  # the joint fit searches a warm-up's T within this factor of the visits'
WARM_UP_XATOL = 0.005  # on log T
LENGTH_SIGMA_START_MM = 0.1
LENGTH_SIGMA_FLOOR_MM = 1e-3
LENGTH_SIGMA_RTOL = 0.05
LENGTH_SIGMA_ROUNDS = 6
# Later sigma_L rounds only refine a good estimate: the method's converging stage does it.
REFINED_BY = {"ukf-slm": "slm", "ukf": "slm", "ekf": "slm"}
# Methods whose answer is the minimum their last stage converges to, and that stage: the
# CV folds run it alone, from the full data's answer (`cross_validate`).
WARM_CV = {"ukf-slm": "slm", "slm": "slm", "lm": "lm"}


@dataclass(frozen=True)
class Settings:
    method: str = "ukf-slm"
    model: ModelKind = "joints"
    cv_folds: int = 10
    seed: int = 0
    robot: str = "irb120"
    hook_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    exclude_outliers: bool = True
    loss: str = "tukey"  # "tukey" | "huber": robust MAP M-estimate; "linear": plain fit
    prior: str = "tolerance"  # "tolerance" (MAP) or "none" (unregularised, the paper's)
    length_sigma_mm: float | None = None  # MAP weight of the cable lengths; None: estimated
    geometry_sigma: GeometrySigma = field(default_factory=GeometrySigma)


def prior_sigma(layout: ParameterLayout, geometry: GeometrySigma | None = None) -> np.ndarray:
    """Plausible size of each parameter's deviation (internal units): the tolerance prior
    and the Kalman filters' initial covariance (`prior.tolerance_sigma`)."""
    return tolerance_sigma(layout, geometry or GeometrySigma())


@dataclass
class Fit:
    """One pass of steps 1-3: the model, "before", the problem solved and its answer."""

    model: CableModel
    base_values: np.ndarray
    problem: Problem
    result: Result
    held: dict[int, Held]  # why a parameter was held at nominal
    condition_number: float
    length_sigma_source: str = ""  # with a prior: "configured" or "estimated"

    @property
    def values(self) -> np.ndarray:
        return self.problem.values(self.result.x)


def fit_before(model: CableModel, measured_mm: np.ndarray, hook_mm: np.ndarray,
               start: np.ndarray | None = None) -> np.ndarray:
    """Full parameter vector: nominal kinematics, configured hook, fitted anchor and l0
    (the nonlinear fit from `start`, the anchor and l0 of a nearby fit, if given)."""
    values = np.zeros(N_PARAMETERS)
    values[HOOK] = hook_mm
    if start is not None:
        values[NUISANCE] = start
    else:
        p = model.hook_positions_mm(values)
        design = np.column_stack([-2 * p, 2 * measured_mm, np.ones_like(measured_mm)])
        target = measured_mm**2 - np.sum(p**2, axis=1)
        linear, *_ = np.linalg.lstsq(design, target, rcond=None)
        values[ANCHOR], values[CABLE_ZERO] = linear[:3], linear[3]

    # then the nonlinear fit of (P0, l0) alone, by our LM (`slm`; scipy.optimize's would
    # cost its import, a third of a second at the command line, for four parameters)
    from station.identify.slm import estimate

    problem = Problem(model, measured_mm, NUISANCE, values, np.ones(N_PARAMETERS))
    values[NUISANCE] = estimate(problem, values[NUISANCE]).x
    return values


def _fit(
    data: PoseData, settings: Settings, layout: ParameterLayout, free: np.ndarray | None,
    warm: Fit | None = None,
) -> Fit:
    """Steps 1-3 on `data`; `free` given skips the choice of free parameters (CV); `warm`
    (a MAP fit of overlapping data, see `cross_validate`) starts every stage from its
    answer."""
    model = CableModel(layout, data, settings.model)
    start = None if warm is None else warm.base_values[NUISANCE]
    base_values = fit_before(model, data.length_mm, np.array(settings.hook_mm, float), start)
    if settings.prior == "tolerance":
        return _fit_map(data, settings, layout, free, model, base_values, warm)
    held: dict[int, Held] = {}
    condition = float("nan")
    fixed_set = free is not None
    if free is None:
        free, held, condition = _base_set(layout, data, base_values)
    problem = _problem(model, data, free, base_values, settings, layout)
    result = get_estimator(settings.method)(problem, problem.x0, seed=settings.seed)
    if not fixed_set and result.correction is None:
        # Identifiability is local: a parameter with no effect at nominal (the wrist roll
        # when the hook sits on the flange axis) may matter at the estimate. Re-decide the
        # base set there once, keeping what is already free, and refit if it grew.
        estimate = problem.values(result.x)
        grown, grown_held, grown_condition = _base_set(layout, data, estimate, keep=free)
        if grown.size > free.size:
            free, held, condition = grown, grown_held, grown_condition
            problem = _problem(model, data, free, base_values, settings, layout)
            second = get_estimator(settings.method)(problem, estimate[free], seed=settings.seed)
            second.elapsed_s += result.elapsed_s
            result = second
    return Fit(model, base_values, problem, result, held, condition)


def _fit_map(
    data: PoseData,
    settings: Settings,
    layout: ParameterLayout,
    free: np.ndarray | None,
    model: CableModel,
    base_values: np.ndarray,
    warm: Fit | None = None,
) -> Fit:
    """Step 2-3 with the tolerance prior: every parameter but the gauge-fixed ones."""
    fixed = gauge_fixed(layout)
    held = {int(k): gauge_held(layout.names[k]) for k in fixed}
    if free is None:
        free = np.setdiff1d(np.arange(N_PARAMETERS), fixed)
    configured = settings.length_sigma_mm
    start_sigma = configured or LENGTH_SIGMA_START_MM
    method, x0 = settings.method, None
    if warm is not None:  # the converging stage alone, from the overlapping fit's answer
        start_sigma = configured or warm.problem.length_sigma_mm
        method, x0 = WARM_CV[settings.method], warm.values[free]
    problem = _problem(
        model, data, free, base_values, settings, layout, length_sigma_mm=start_sigma,
    )
    problem, result = map_estimate(problem, method, settings.seed, configured is None, x0)
    # The MAP problem's conditioning: the augmented Jacobian [J / sigma_L; diag(1/sigma)].
    condition = _condition_number(problem.objective_and_jacobian(result.x)[1])
    source = "configured" if configured else "estimated"
    return Fit(model, base_values, problem, result, held, condition, source)


def map_estimate(
    problem: Problem, method: str, seed: int = 0, estimate_sigma: bool = True,
    x0: np.ndarray | None = None,
) -> tuple[Problem, Result]:
    """Run `method` on a MAP problem from x0 (default the prior mean); with
    `estimate_sigma`, iterate sigma_L to the fixed point sigma_L^2 = RSS / (N - gamma)
    (module doc, step 3), each round from the last estimate. Returns the problem with the
    sigma_L used and the estimator's result."""
    start = time.perf_counter()
    result = get_estimator(method)(problem, problem.x0 if x0 is None else x0, seed=seed)
    refine = get_estimator(REFINED_BY.get(method, method))
    first_message, history, iterations = result.message, list(result.history), result.n_iterations
    rounds = 1
    while estimate_sigma and rounds < LENGTH_SIGMA_ROUNDS:
        rss = float(result.residuals_mm @ result.residuals_mm)
        dof = max(problem.n_poses - problem.effective_parameters(result.x), 1.0)
        sigma = max(float(np.sqrt(rss / dof)), LENGTH_SIGMA_FLOOR_MM)
        if abs(sigma / problem.length_sigma_mm - 1.0) <= LENGTH_SIGMA_RTOL:
            break
        problem = problem.with_length_sigma(sigma)
        result = refine(problem, result.x, seed=seed)
        history += result.history
        iterations += result.n_iterations
        rounds += 1
    result.elapsed_s = time.perf_counter() - start
    result.history, result.n_iterations = history, iterations
    if rounds > 1:
        refined = REFINED_BY.get(method, method)
        result.message = f"{first_message}; then {refined} ({result.message})"
    if estimate_sigma:
        result.message += f"; sigma_L {problem.length_sigma_mm:.4g} mm after {rounds} round(s)"
    return problem, result


def _joint_drift_fit(fit: Fit, measured: PoseData, drift: DriftFit, settings: Settings
                     ) -> tuple[Fit, DriftFit]:
    """Step 0's joint fit (`_joint_shape_fit`) of the visits' shape and, if they had one,
    of the best shape of the other family (polynomial or warm-up): the one with the
    smaller BIC over every kept pose, N log(RSS / N) + p log N (p the shape's parameters,
    a warm-up's T among them; RSS of the whitened cable residuals). The visits alone pick
    a cubic for a warm-up in about a quarter of the collections (virtual cell, creep
    0.3 mm, 11-12 visits), and a cubic misses a warm-up by microns at the start."""
    fits = [_joint_shape_fit(fit, measured, shape, settings)
            for shape in (drift, drift.rival) if shape is not None]
    joint, found, _ = min(fits, key=lambda f: f[2])
    return joint, found


def _joint_shape_fit(fit: Fit, measured: PoseData, drift: DriftFit, settings: Settings
                     ) -> tuple[Fit, DriftFit, float]:
    """Step 0's joint fit of one shape, and its BIC (`_joint_drift_fit`): the kinematics
    and the drift's shape together, from `fit` (on the poses corrected by the visits'
    drift) and the visits' coefficients of that shape, on the `measured`
    (uncorrected) kept poses: L_i = f(q_i; theta) + d(t_i), d(t_first) = 0, the
    constant staying in the cable zero. The problem is `fit`'s with the drift's columns
    and the visits whitened as repeats of one pose (`OffsetProblem`, `Repeats`: their
    noise the drift fit's, every pose's scatter sigma_L); it is solved by the converging
    stage (SLM, or LM for `lm`) with sigma_L re-estimated as in step 3. A warm-up's time
    constant T, on which the
    columns depend, is the one minimising that problem's cost (at the fit's sigma_L),
    searched (bounded Brent on log T) within a factor WARM_UP_SEARCH of the visits'."""
    clock = drift_fit.clock_of(measured, drift)
    method = gauss_newton_stage(settings.method)
    x0 = np.r_[fit.result.x, drift.coefficients[1:]]
    sigma_l = (fit.problem.length_sigma_mm if fit.problem.has_prior else
               float(np.sqrt(np.mean(fit.problem.residuals(fit.result.x) ** 2))))
    visits = np.flatnonzero(measured.reference) if measured.reference is not None else []
    repeats = (Repeats(np.asarray(visits), float(drift.noise_mm), float(sigma_l))
               if len(visits) > 1 and drift.noise_mm else None)

    def solve(shape: DriftFit, estimate_sigma: bool) -> tuple[OffsetProblem, Result]:
        problem = OffsetProblem(fit.problem, shape.columns(clock), DRIFT_PRIOR_SIGMA_MM,
                                measured.length_mm, repeats)
        if problem.has_prior:
            return map_estimate(problem, method, settings.seed, estimate_sigma, x0)  # type: ignore
        return problem, get_estimator(method)(problem, x0, seed=settings.seed)

    if drift.time_constant is not None:
        import scipy.optimize  # imported with scipy.stats by the drift's F test already

        def cost(log_t: float) -> float:
            problem, result = solve(replace(drift, time_constant=float(np.exp(log_t))), False)
            f = problem.objective(result.x)
            return float(f @ f)

        around = np.log(drift.time_constant)
        low = max(around - np.log(WARM_UP_SEARCH), np.log(drift_fit.WARM_UP_TAU[0]))
        high = min(around + np.log(WARM_UP_SEARCH), np.log(drift_fit.WARM_UP_TAU[-1]))
        best = scipy.optimize.minimize_scalar(cost, bounds=(low, high), method="bounded",
                                              options={"xatol": WARM_UP_XATOL})
        drift = replace(drift, time_constant=float(np.exp(best.x)))
    problem, result = solve(drift, settings.length_sigma_mm is None)
    condition = (_condition_number(problem.objective_and_jacobian(result.x)[1])
                 if problem.has_prior else fit.condition_number)
    result.message = (f"{fit.result.message}; then the drift's shape jointly with the "
                      f"kinematics by {method}: {result.message}")
    result.elapsed_s += fit.result.elapsed_s
    result.history = fit.result.history + result.history
    joint = Fit(fit.model, fit.base_values, problem, result, fit.held, condition,
                fit.length_sigma_source)
    r = problem.residuals(result.x)
    n_shape = problem.columns.shape[1] + (drift.time_constant is not None)
    bic = r.size * np.log(max(float(r @ r), 1e-18) / r.size) + n_shape * np.log(r.size)
    return joint, drift_fit.with_shape(drift, problem.offsets(result.x)), float(bic)


def _condition_number(jac: np.ndarray) -> float:
    """Condition number of a Jacobian with unit-norm columns (the data alone, no prior)."""
    norms = np.linalg.norm(jac, axis=0)
    norms[norms == 0] = 1.0
    singular = np.linalg.svd(jac / norms, compute_uv=False)
    return float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")


def identification_problem(data: PoseData, settings: Settings) -> Problem:
    """The problem `calibrate` hands its estimator for `data` (steps 1-2; with the prior,
    at the cable-length sigma the fit converged to), e.g. for benchmarks."""
    layout = ParameterLayout.for_robot(load_robot(settings.robot))
    return _fit(data, settings, layout, None).problem


def _base_set(
    layout: ParameterLayout, data: PoseData, values: np.ndarray, keep: np.ndarray | None = None
) -> tuple[np.ndarray, dict[int, Held], float]:
    """Base parameter set at `values` (always holding the anchor, cable zero and `keep`),
    decided on the joints model's Jacobian.

    The base set is a property of the kinematics and the poses. In the cartesian model the
    controller's rounded positions are slightly inconsistent with FK, which would make
    exact dependencies look merely ill-conditioned (condition numbers ~1e5, not ~1e1).
    """
    jac = CableModel(layout, data, "joints").predict_and_jacobian(values)[1]
    forced = NUISANCE if keep is None else np.union1d(NUISANCE, keep)
    found = base_parameters(jac, list(layout.names), np.arange(N_PARAMETERS), forced=forced)
    return found.base, found.dropped, found.condition_number


def _problem(
    model: CableModel,
    data: PoseData,
    free: np.ndarray,
    base_values: np.ndarray,
    settings: Settings,
    layout: ParameterLayout,
    length_sigma_mm: float | None = None,
) -> Problem:
    """The estimators' problem; MAP (prior mean "before") when length_sigma_mm is given."""
    if data.n_poses <= free.size:
        raise StationError(
            f"{data.source or 'data'}: {data.n_poses} poses are too few: a fit needs more poses "
            f"than parameters, and these poses leave {free.size} parameters to fit (the anchor, "
            f"the cable zero and what the poses can tell apart); measure more poses (a full "
            f"plan has 120)"
        )
    return Problem(
        model,
        data.length_mm,
        free,
        base_values,
        prior_sigma(layout, settings.geometry_sigma),
        prior_mean=None if length_sigma_mm is None else base_values,
        length_sigma_mm=length_sigma_mm,
    )


# calibrate's `progress(text, fraction)`: what it does now and how far it is (0..1); the
# fit and the screening take the first FIT_SHARE, the cross-validation folds the rest.
Progress = Callable[[str, float], None]
FIT_SHARE = 0.3


def cross_validate(
    data: PoseData, settings: Settings, layout: ParameterLayout, free: np.ndarray,
    full: Fit | None = None, progress: Progress | None = None,
) -> np.ndarray:
    """Held-out residual of every pose from `settings.cv_folds`-fold CV (seeded shuffle).

    A fold's answer is its own fit's. With the tolerance prior and a method whose answer
    is the minimum its last stage converges to (`WARM_CV`), that minimum does not depend
    on where the search starts (the MAP cost is well-posed), so each fold starts its last
    stage, its anchor fit and its sigma_L from `full` (the fit of all the data) instead of
    repeating the first stage (the UKF's pass over the poses) from the prior: the same
    folds' minima in a fraction of the time (the unit tests compare both ways)."""
    folds = settings.cv_folds
    order = np.random.default_rng(settings.seed).permutation(data.n_poses)
    held_out = np.empty(data.n_poses)
    warm = full if (full is not None and settings.prior == "tolerance"
                    and settings.method in WARM_CV) else None
    for k, fold in enumerate(np.array_split(order, folds)):
        if progress is not None:
            progress(f"cross-validation: fold {k + 1} of {folds}",
                     FIT_SHARE + (1 - FIT_SHARE) * k / folds)
        train = np.setdiff1d(order, fold)
        fit = _fit(data.subset(train), settings, layout, free, warm)
        test = data.subset(fold)
        predicted = CableModel(layout, test, settings.model).predict(fit.values)
        if fit.result.correction is not None:
            predicted = predicted + fit.result.correction.predict_mm(test.joints_deg)
        held_out[fold] = predicted - test.length_mm
    return held_out


def check_settings(data: PoseData, settings: Settings) -> None:
    """StationError, before any fitting, for data or settings `calibrate` cannot use."""
    validate(data, settings.robot)
    check_pose_count(data.n_poses, data.source or "data")
    get_estimator(settings.method)  # fail fast on an unknown method
    if settings.prior not in PRIORS:
        raise StationError(f"unknown prior {settings.prior!r} (choose {', '.join(PRIORS)})")
    if settings.length_sigma_mm is not None and not settings.length_sigma_mm > 0:
        raise StationError("--length-sigma must be > 0 mm")
    if settings.cv_folds and not 2 <= settings.cv_folds <= data.n_poses:
        raise StationError(
            f"--cv {settings.cv_folds}: {data.n_poses} poses allow 2 to {data.n_poses} "
            f"cross-validation folds"
        )
    if settings.loss not in robust.LOSSES:
        raise StationError(f"unknown loss {settings.loss!r} (choose {', '.join(robust.LOSSES)})")


def _screen(fit: Fit, settings: Settings, tell: Progress) -> tuple[np.ndarray, Any]:
    """The poses the first fit flags as outliers, and the robust screening that found them
    (None for the plain fit's MAD rule); tell(text, fraction): the screening as it starts."""
    if settings.loss != "linear" and fit.result.correction is None:
        tell(f"screening the poses for outliers ({settings.loss} loss)", FIT_SHARE / 2)
        _, _, screening = robust_estimate(
            fit.problem, fit.result, settings.method, settings.loss, settings.seed,  # type: ignore
            estimate_sigma=settings.length_sigma_mm is None)
        return screening.outliers, screening
    residuals = fit.problem.residuals(fit.result.x)
    return robust.outliers_of(residuals, robust.mad_scale(residuals, fit.problem.n_free)), None


def _prior_json(settings: Settings, layout: ParameterLayout, fit: Fit) -> dict[str, Any]:
    """CAL.json's "prior": its kind, the cable-length sigma used and where it came from,
    the gauge-fixed parameters, where the robot's tolerances came from."""
    return {
        "kind": settings.prior,
        "length_sigma_mm": fit.problem.length_sigma_mm,
        "length_sigma_source": _SIGMA_SOURCES.get(fit.length_sigma_source, ""),
        "gauge_fixed": [layout.names[k] for k in gauge_fixed(layout)]
        if settings.prior == "tolerance"
        else [],
        "tolerance_sources": dict(layout.robot.tolerances.source)
        if layout.robot.tolerances
        else {},
    }


def calibrate(data: PoseData, settings: Settings = Settings(), *,
              progress: Progress | None = None) -> Calibration:
    """Identify the robot's parameters from measured poses (see the module docstring);
    `progress(text, fraction)` hears each stage as it starts."""
    tell = progress or (lambda text, fraction: None)
    check_settings(data, settings)
    layout = ParameterLayout.for_robot(load_robot(settings.robot))
    start = time.perf_counter()
    measured = data
    data, drift = remove_drift(data)
    tell(f"fitting {settings.method} to the {data.n_poses} poses", 0.0)
    fit = _fit(data, settings, layout, None)
    model, held, condition = fit.model, fit.held, fit.condition_number
    flagged, screening = _screen(fit, settings, tell)
    # --keep-outliers: reported (outlier_share, blocks, warnings), not excluded
    outliers = flagged if settings.exclude_outliers else np.array([], int)
    used = data
    if outliers.size:
        used = data.subset(np.setdiff1d(np.arange(data.n_poses), outliers))
        fit = _fit(used, settings, layout, fit.problem.free)
        if settings.prior == "tolerance":
            condition = fit.condition_number  # of the MAP problem actually solved
    kept = np.setdiff1d(np.arange(data.n_poses), outliers)
    if drift.found and fit.result.correction is None:
        fit, drift = _joint_drift_fit(fit, measured.subset(kept), drift, settings)
        data = drift_fit.corrected(measured, drift)
        used = data.subset(kept)
    problem, result, base_values = fit.problem, fit.result, fit.base_values
    elapsed = time.perf_counter() - start
    residuals_before = model.predict(base_values) - data.length_mm  # the anchor fit in use
    values = fit.values
    residuals_after = model.predict(values) - data.length_mm
    if result.correction is not None:
        residuals_after = residuals_after + result.correction.predict_mm(data.joints_deg)
    inliers = np.setdiff1d(np.arange(data.n_poses), outliers)
    cv_residuals = None
    if settings.cv_folds:
        cv_residuals = cross_validate(used, settings, layout, problem.free, fit, progress)
    identified, held = _identified(problem.free, result.correction, held)
    sigma = np.full(N_PARAMETERS, np.nan)
    sigma[problem.free] = result.sigma[: problem.free.size]  # [kinematics; drift shape]
    tolerance = prior_sigma(layout, settings.geometry_sigma)
    return Calibration(
        method=settings.method,
        model=settings.model,
        robot=settings.robot,
        n_poses=data.n_poses,
        values=values,
        base_values=base_values,
        sigma=sigma,
        identified=identified,
        held=held,
        metrics={
            "before": length_metrics(residuals_before[inliers]),
            "after": length_metrics(residuals_after[inliers]),
            "cv": None if cv_residuals is None else length_metrics(cv_residuals),
        },
        residuals_before_mm=residuals_before,
        residuals_after_mm=residuals_after,
        cv_residuals_mm=cv_residuals,
        outliers=[int(i) for i in outliers],
        condition_number=condition,
        elapsed_s=elapsed,
        history=result.history,
        status=result.status,
        message=result.message,
        correction=result.correction,
        envelope=Envelope.from_joints(used.joints_deg),
        prior_sigma=tolerance,
        determined=[determined(tolerance[k], sigma[k]) for k in range(N_PARAMETERS)],
        extra={"settings": settings_json(settings), "prior": _prior_json(settings, layout, fit),
               **robust.screening_json(flagged, data.n_poses, settings.loss, screening,
                                       excluded=settings.exclude_outliers),
               "drift": drift.to_json()},
        source_sha256=measured.source_sha256,
        provenance=provenance(measured),
    )


def _identified(free: np.ndarray, correction: Any, held: dict[int, Held]
                ) -> tuple[np.ndarray, dict[int, Held]]:
    """Which parameters the data identified, and why each other one is held. A
    non-parametric correction (rbf) leaves the kinematics at the "before" fit: only the
    nuisance parameters are identified, the others are held by the correction."""
    identified = np.zeros(N_PARAMETERS, bool)
    identified[free if correction is None else np.intersect1d(free, NUISANCE)] = True
    if correction is not None:
        compensated = np.setdiff1d(free, NUISANCE)
        held = {**held, **{int(k): Held(HoldCause.CORRECTION) for k in compensated}}
    return identified, held


def provenance(data: PoseData) -> dict[str, str]:
    """Where and when a calibration was identified, and from which file: kept in CAL.json
    beside its digest, not in it (station.model.digest)."""
    return {
        "host": platform.node(),
        "identified_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        .replace("+00:00", "Z"),
        "source_file": data.source,
    }


_SIGMA_SOURCES = {
    "configured": "configured (--length-sigma)",
    "estimated": "estimated from the residuals: sqrt(RSS / (N - effective parameters)), "
    "iterated to a fixed point",
}


def settings_json(settings: Settings) -> dict:
    """The settings a calibration was made with, so it can be reproduced exactly."""
    g = settings.geometry_sigma
    return {
        "method": settings.method,
        "model": settings.model,
        "cv_folds": settings.cv_folds,
        "seed": settings.seed,
        "robot": settings.robot,
        "hook_mm": [float(v) for v in settings.hook_mm],
        "exclude_outliers": settings.exclude_outliers,
        "loss": settings.loss,
        "prior": settings.prior,
        "length_sigma_mm": settings.length_sigma_mm,
        "geometry_sigma": {
            "anchor_mm": g.anchor_mm,
            "hook_mm": g.hook_mm,
            "cable_zero_mm": g.cable_zero_mm,
        },
    }


def prior_settings_from_json(doc: dict) -> dict:
    """The prior's Settings fields from a recorded settings dict (`settings_json`, or
    dataclasses.asdict of Settings). Records from before the prior existed were made
    without one: prior "none"; from before the robust fit, with the plain one: loss
    "linear" (their capped z-score screening is gone)."""
    sigma = doc.get("geometry_sigma")
    length = doc.get("length_sigma_mm")
    return {
        "loss": str(doc.get("loss", "linear")),
        "prior": str(doc.get("prior", "none")),
        "length_sigma_mm": None if length is None else float(length),
        "geometry_sigma": GeometrySigma()
        if not sigma
        else GeometrySigma(
            float(sigma["anchor_mm"]), float(sigma["hook_mm"]), float(sigma["cable_zero_mm"])
        ),
    }
