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

With the prior, step 3 also chooses the prior's scale (`prior_scale` "evidence", the
default: one factor for the DH lengths, one for the DH angles and one per term family,
type-II maximum likelihood with sigma_L, `station.identify.prior_scale`); the CV folds
keep the full data's factors and re-estimate sigma_L. Term families
(`station.model.terms`: `terms` a tuple of families, or "auto") extend the model
after step 4: "auto" compares, on the poses step 4 kept, the evidence of the geometric
model and of models with each family added (forward selection, `term_select`), keeps
the families the data support, then repeats step 4 with them. Finally the fit's
residual is compared with the measurement's noise (`station.identify.adequacy`).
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
from station.identify import adequacy as adequacy_test
from station.identify import drift as drift_fit
from station.identify import gauss_newton_stage, get_estimator, robust, term_select
from station.identify import prior_scale as scale_fit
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
from station.identify.robust_fit import robust_estimate, robust_from
from station.inputs.poses import check_pose_count
from station.model.calibration import Calibration
from station.model.data import PoseData, validate
from station.model.envelope import Envelope
from station.model.held import Held, HoldCause
from station.model.measurement import CableModel, ModelKind
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout
from station.model.terms import families as term_families
from station.model.terms.model import cable_model
from station.model.terms.statics import Loads
from station.model.terms.termset import TermSet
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
SCALE_ROUNDS = 10  # refits while the prior's scale factors settle (within LENGTH_SIGMA_RTOL)
PRIOR_SCALES = ("evidence", "fixed")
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
    terms: str | tuple[str, ...] = "auto"  # "auto" or the term families (): none
    prior_scale: str = "evidence"  # "evidence": chosen per kind by the data; "fixed": 1
    approach: str = "row order"  # how the poses were approached ("fixed": from below)
    payload_kg: float = 0.0  # the loads on the joints (compliance); 0: none known
    payload_com_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cable_force_n: tuple[float, float] = (0.0, 0.0)
    cable_range_mm: tuple[float, float] = (100.0, 1000.0)
    sensor_sigma_mm: float | None = None  # noise of one pose's length (adequacy); None: unknown
    sensor_sigma_source: str = "not known"

    def loads(self, robot: object) -> Loads:
        """The loads on the joints: the robot's link masses and the cell's payload and
        cable pull."""
        return Loads(getattr(robot, "masses", None), self.payload_kg, self.payload_com_mm,
                     self.cable_force_n, self.cable_range_mm)


class TooFewPoses(StationError):
    """A fit asked for more free parameters than there are poses."""


def prior_sigma(layout: ParameterLayout, geometry: GeometrySigma | None = None,
                terms: TermSet | None = None) -> np.ndarray:
    """Plausible size of each parameter's deviation (internal units): the tolerance prior
    and the Kalman filters' initial covariance (`prior.tolerance_sigma`), then each term
    family's prior (`terms.families`)."""
    sigma = tolerance_sigma(layout, geometry or GeometrySigma())
    if terms is None or not terms.families:
        return sigma
    return np.r_[sigma, terms.prior_sigma(layout.robot)]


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
    terms: TermSet | None = None  # the term families of the model
    scale: scale_fit.ScaleFit | None = None  # the prior's scale the evidence chose

    @property
    def values(self) -> np.ndarray:
        return self.problem.values(self.result.x)


def fit_before(model: CableModel, measured_mm: np.ndarray, hook_mm: np.ndarray,
               start: np.ndarray | None = None) -> np.ndarray:
    """Full parameter vector: nominal kinematics, configured hook, fitted anchor and l0
    (the nonlinear fit from `start`, the anchor and l0 of a nearby fit, if given)."""
    values = np.zeros(model.n_values)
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

    problem = Problem(model, measured_mm, NUISANCE, values, np.ones(model.n_values))
    values[NUISANCE] = estimate(problem, values[NUISANCE]).x
    return values


def _fit(
    data: PoseData, settings: Settings, layout: ParameterLayout, free: np.ndarray | None,
    warm: Fit | None = None, terms: TermSet | None = None, start: Fit | None = None,
    factors: dict[str, float] | None = None,
) -> Fit:
    """Steps 1-3 on `data` with the term families of `terms`; `free` given skips the
    choice of free parameters (CV); `warm` (a MAP fit of overlapping data, see
    `cross_validate`) starts every stage from its answer and keeps its prior scale;
    `start` (a fit of the same data with fewer families, `term_select`) starts the
    converging stage from its answer, the new families at their prior mean; `factors`
    given fixes the prior's scale factors (missing groups: 1) instead of estimating them."""
    model = cable_model(layout, data, settings.model, terms)
    begin = None if warm is None else warm.base_values[NUISANCE]
    base_values = fit_before(model, data.length_mm, np.array(settings.hook_mm, float), begin)
    if settings.prior == "tolerance":
        return _fit_map(data, settings, layout, free, model, base_values, warm, terms, start,
                        factors)
    held: dict[int, Held] = {}
    condition = float("nan")
    fixed_set = free is not None
    if free is None:
        free, held, condition = _base_set(layout, data, base_values, terms=terms)
    problem = _problem(model, data, free, base_values, settings, layout, terms=terms)
    result = get_estimator(settings.method)(problem, problem.x0, seed=settings.seed)
    if not fixed_set and result.correction is None:
        # Identifiability is local: a parameter with no effect at nominal (the wrist roll
        # when the hook sits on the flange axis) may matter at the estimate. Re-decide the
        # base set there once, keeping what is already free, and refit if it grew.
        estimate = problem.values(result.x)
        grown, grown_held, grown_condition = _base_set(layout, data, estimate, keep=free,
                                                          terms=terms)
        if grown.size > free.size:
            free, held, condition = grown, grown_held, grown_condition
            problem = _problem(model, data, free, base_values, settings, layout, terms=terms)
            second = get_estimator(settings.method)(problem, estimate[free], seed=settings.seed)
            second.elapsed_s += result.elapsed_s
            result = second
    return Fit(model, base_values, problem, result, held, condition, terms=terms)


def _fit_map(
    data: PoseData,
    settings: Settings,
    layout: ParameterLayout,
    free: np.ndarray | None,
    model: CableModel,
    base_values: np.ndarray,
    warm: Fit | None = None,
    terms: TermSet | None = None,
    start: Fit | None = None,
    fixed_factors: dict[str, float] | None = None,
) -> Fit:
    """Step 2-3 with the tolerance prior: every parameter but the gauge-fixed ones, the
    prior's scale chosen by the evidence unless `settings.prior_scale` is "fixed", the
    factors are given (`fixed_factors`) or the fit is a CV fold (`warm`, which keeps the
    full data's)."""
    fixed = gauge_fixed(layout)
    held = {int(k): gauge_held(layout.names[k]) for k in fixed}
    if free is None:
        free = np.setdiff1d(np.arange(model.n_values), fixed)
    configured = settings.length_sigma_mm
    start_sigma = configured or LENGTH_SIGMA_START_MM
    method, x0 = settings.method, None
    if warm is not None:  # the converging stage alone, from the overlapping fit's answer
        start_sigma = configured or warm.problem.length_sigma_mm
        method, x0 = WARM_CV[settings.method], warm.values[free]
    elif start is not None:  # a nested model's answer, the new families at their mean
        start_sigma = configured or start.problem.length_sigma_mm
        begin = base_values.copy()
        begin[: start.values.size] = start.values
        method, x0 = gauss_newton_stage(settings.method), begin[free]
    problem = _problem(
        model, data, free, base_values, settings, layout, length_sigma_mm=start_sigma,
        terms=terms,
    )
    groups = None
    factors: dict[str, float] = {}
    kept_scale = None
    if settings.prior_scale == "evidence":
        groups = scale_groups(problem, terms)
        source = warm if warm is not None else start
        if source is not None and source.scale is not None:
            factors = dict(source.scale.factors)
        if fixed_factors is not None:
            factors = dict(fixed_factors)
        if warm is not None or fixed_factors is not None:  # kept, not re-estimated
            problem = problem.with_prior_scale(scale_vector(groups, factors))
            groups = None
            kept_scale = warm.scale if warm is not None else None
    problem, result, found = map_estimate(problem, method, settings.seed, configured is None,
                                          x0, groups=groups, factors=factors)
    if found is None:
        found = kept_scale
    # The MAP problem's conditioning: the augmented Jacobian [J / sigma_L; diag(1/sigma)].
    condition = _condition_number(problem.objective_and_jacobian(result.x)[1])
    source_text = "configured" if configured else "estimated"
    return Fit(model, base_values, problem, result, held, condition, source_text, terms,
               found)


def scale_groups(problem: Problem, terms: TermSet | None) -> list[str | None]:
    """The prior-scale group of each free parameter of a MAP problem (`prior_scale`)."""
    layout = problem.model.layout
    names = [*layout.names, *([] if terms is None else terms.names)]
    units = [*layout.units, *([] if terms is None else terms.units)]
    family = [None] * N_PARAMETERS + ([] if terms is None else terms.family_of)
    free = problem.free
    return scale_fit.groups_of([names[k] for k in free], [units[k] for k in free],
                               [family[k] for k in free])


def scale_vector(groups: list[str | None], factors: dict[str, float]) -> np.ndarray:
    """The per-parameter multiplier of the prior sigma for group factors."""
    return np.array([1.0 if g is None else float(factors.get(g, 1.0)) for g in groups])


def map_estimate(
    problem: Problem, method: str, seed: int = 0, estimate_sigma: bool = True,
    x0: np.ndarray | None = None, *, groups: list[str | None] | None = None,
    factors: dict[str, float] | None = None,
) -> tuple[Problem, Result, scale_fit.ScaleFit | None]:
    """Run `method` on a MAP problem from x0 (default the prior mean); with
    `estimate_sigma`, iterate sigma_L to the fixed point sigma_L^2 = RSS / (N - gamma)
    (module doc, step 3), each round from the last estimate; with `groups` (one per free
    parameter, `scale_groups`), the prior's scale factors too, by the evidence
    (`prior_scale.maximise` on the linearisation at each round's answer), from `factors`.
    Returns the problem with the sigma_L (and prior scale) used, the estimator's result and
    the evidence's optimum (None without `groups`)."""
    start = time.perf_counter()
    if groups is not None:
        problem = problem.with_prior_scale(scale_vector(groups, factors or {}))
    result = get_estimator(method)(problem, problem.x0 if x0 is None else x0, seed=seed)
    refine = get_estimator(REFINED_BY.get(method, method))
    first_message, history, iterations = result.message, list(result.history), result.n_iterations
    rounds = 1
    found = None
    current = dict(factors or {})
    limit = SCALE_ROUNDS if groups is not None else LENGTH_SIGMA_ROUNDS
    while (estimate_sigma or groups is not None) and rounds <= limit:
        if groups is not None:
            found = _scale_at(problem, result.x, groups, current, estimate_sigma)
            sigma = found.length_sigma_mm
            change = max([abs(found.factors[g] / current.get(g, 1.0) - 1.0)
                          for g in found.factors] + [abs(sigma / problem.length_sigma_mm - 1.0)])
            settled = change <= LENGTH_SIGMA_RTOL
            current = dict(found.factors)
        else:
            rss = float(result.residuals_mm @ result.residuals_mm)
            dof = max(problem.n_poses - problem.effective_parameters(result.x), 1.0)
            sigma = max(float(np.sqrt(rss / dof)), LENGTH_SIGMA_FLOOR_MM)
            settled = abs(sigma / problem.length_sigma_mm - 1.0) <= LENGTH_SIGMA_RTOL
        if settled or rounds == limit:
            break
        problem = problem.with_length_sigma(sigma)
        if groups is not None:
            problem = problem.with_prior_scale(scale_vector(groups, current))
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
    if found is not None:
        result.message += "; prior scale " + ", ".join(
            f"{g} x{v:.3g}" for g, v in sorted(found.factors.items()))
    return problem, result, found


def _scale_at(problem: Problem, x: np.ndarray, groups: list[str | None],
              factors: dict[str, float], estimate_sigma: bool) -> scale_fit.ScaleFit:
    """The evidence's optimum on the linearisation of `problem` at x."""
    r, jac = problem.residuals_and_jacobian(x)
    r_m = scale_fit.linearised(r, jac, x, problem.prior_mean)
    return scale_fit.maximise(jac, r_m, problem.unscaled_prior_sigma, groups,
                              problem.length_sigma_mm, factors, estimate_sigma=estimate_sigma,
                              sigma_floor_mm=LENGTH_SIGMA_FLOOR_MM,
                              hyper_log_sigma=problem.model.layout.robot.prior_scale.log_sigma)


def evidence_of(fit: Fit) -> float:
    """ln E of a MAP fit at its answer (`prior_scale.log_evidence` on its linearisation,
    at the prior scale and sigma_L it was solved with): what `auto` compares."""
    problem, x = fit.problem, fit.result.x
    r, jac = problem.residuals_and_jacobian(x)
    r_m = scale_fit.linearised(r, jac, x, problem.prior_mean)
    return scale_fit.log_evidence(jac, r_m, problem.prior_sigma, problem.length_sigma_mm)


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
            return map_estimate(problem, method, settings.seed, estimate_sigma, x0)[:2]  # type: ignore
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
                fit.length_sigma_source, fit.terms, fit.scale)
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


def identification_problem(data: PoseData, settings: Settings,
                           terms: TermSet | None = None) -> Problem:
    """The problem `calibrate` hands its estimator for `data` (steps 1-2; with the prior,
    at the cable-length sigma the fit converged to), e.g. for benchmarks; with the term
    families of `terms` (a calibration's `terms`), else the geometric model."""
    layout = ParameterLayout.for_robot(load_robot(settings.robot))
    return _fit(data, settings, layout, None, terms=terms).problem


def _base_set(
    layout: ParameterLayout, data: PoseData, values: np.ndarray, keep: np.ndarray | None = None,
    terms: TermSet | None = None,
) -> tuple[np.ndarray, dict[int, Held], float]:
    """Base parameter set at `values` (always holding the anchor, cable zero and `keep`),
    decided on the joints model's Jacobian; term parameters after the geometric ones.

    The base set is a property of the kinematics and the poses. In the cartesian model the
    controller's rounded positions are slightly inconsistent with FK, which would make
    exact dependencies look merely ill-conditioned (condition numbers ~1e5, not ~1e1).
    """
    model = cable_model(layout, data, "joints", terms)
    jac = model.predict_and_jacobian(values)[1]
    names = [*layout.names, *([] if terms is None else terms.names)]
    forced = NUISANCE if keep is None else np.union1d(NUISANCE, keep)
    found = base_parameters(jac, names, np.arange(N_PARAMETERS), forced=forced)
    base, dropped = found.base, dict(found.dropped)
    if model.n_values > N_PARAMETERS:  # terms: tested after the geometric base set
        extra = base_parameters(jac, names, np.arange(N_PARAMETERS, model.n_values),
                                forced=base)
        base, dropped = extra.base, {**dropped, **extra.dropped}
        return base, dropped, extra.condition_number
    return base, dropped, found.condition_number


def term_identifiability(fit: Fit) -> dict[str, str]:
    """For each term parameter of a fit: "" when the poses identify it beside the
    geometric base set (`identifiability.base_parameters` with that set forced, on the
    joints model's Jacobian at the estimate), else why not."""
    terms = fit.terms
    if terms is None or not terms.families:
        return {}
    layout = fit.model.layout
    data = fit.model.data  # type: ignore[attr-defined]
    _, dropped, _ = _base_set(layout, data, fit.values, terms=terms)
    names = [*layout.names, *terms.names]
    return {names[k]: str(dropped[k]) if k in dropped else ""
            for k in range(N_PARAMETERS, fit.model.n_values)}


def _problem(
    model: CableModel,
    data: PoseData,
    free: np.ndarray,
    base_values: np.ndarray,
    settings: Settings,
    layout: ParameterLayout,
    length_sigma_mm: float | None = None,
    terms: TermSet | None = None,
) -> Problem:
    """The estimators' problem; MAP (prior mean "before") when length_sigma_mm is given."""
    if data.n_poses <= free.size:
        raise TooFewPoses(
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
        prior_sigma(layout, settings.geometry_sigma, terms),
        prior_mean=None if length_sigma_mm is None else base_values,
        length_sigma_mm=length_sigma_mm,
        weights=data.weight,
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
    terms = None if full is None else full.terms
    for k, fold in enumerate(np.array_split(order, folds)):
        if progress is not None:
            progress(f"cross-validation: fold {k + 1} of {folds}",
                     FIT_SHARE + (1 - FIT_SHARE) * k / folds)
        train = np.setdiff1d(order, fold)
        fit = _fit(data.subset(train), settings, layout, free, warm, terms)
        test = data.subset(fold)
        predicted = cable_model(layout, test, settings.model, terms).predict(fit.values)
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
    if settings.prior_scale not in PRIOR_SCALES:
        raise StationError(f"unknown prior scale {settings.prior_scale!r} (choose "
                           f"{', '.join(PRIOR_SCALES)})")
    if settings.length_sigma_mm is not None and not settings.length_sigma_mm > 0:
        raise StationError("--length-sigma must be > 0 mm")
    if settings.sensor_sigma_mm is not None and not settings.sensor_sigma_mm > 0:
        raise StationError("--sensor-sigma must be > 0 mm")
    if settings.cv_folds and not 2 <= settings.cv_folds <= data.n_poses:
        raise StationError(
            f"--cv {settings.cv_folds}: {data.n_poses} poses allow 2 to {data.n_poses} "
            f"cross-validation folds"
        )
    if settings.loss not in robust.LOSSES:
        raise StationError(f"unknown loss {settings.loss!r} (choose {', '.join(robust.LOSSES)})")
    if settings.approach not in term_families.APPROACHES:
        raise StationError(f"unknown approach {settings.approach!r} (choose "
                           f"{', '.join(term_families.APPROACHES)})")


@dataclass
class _Model:
    """Steps 1-4 with the model chosen: the fit (of the kept poses once outliers are out),
    the flagged rows and the screening that found them, the term families, how they were
    chosen."""

    fit: Fit
    flagged: np.ndarray
    screening: Any
    terms: TermSet | None
    selection: dict


def _choose_model(data: PoseData, settings: Settings, layout: ParameterLayout, tell: Progress
                  ) -> _Model:
    """Steps 1-4 at the prior as given (scale 1), then, on the poses that screening keeps,
    the term families (`auto`) and the prior's scale (a block of gross errors would bend
    the evidence's choice of the scale), and step 4 again with the model they make, from
    that model's answer. tell(text, fraction): each stage as it starts."""
    requested = (settings.terms if settings.terms == "auto"
                 else term_families.parse_terms(",".join(settings.terms)))
    tell(f"fitting {settings.method} to the {data.n_poses} poses", 0.0)
    fit = _fit(data, settings, layout, None, factors={})
    if settings.loss != "linear":
        tell(f"screening the poses for outliers ({settings.loss} loss)", FIT_SHARE / 3)
    screening, flagged = _screen(fit, settings)
    inputs = _term_inputs(settings, layout, fit)
    selection: dict = {"requested": requested if requested == "auto" else list(requested)}
    chosen: tuple[str, ...] = () if requested == "auto" else tuple(requested)
    for name in chosen:
        why = term_families.unavailable(name, layout.robot, inputs.loads)
        if why:
            raise StationError(f"--terms {name}: {why}")
    outliers = flagged if settings.exclude_outliers else np.array([], int)
    kept = np.setdiff1d(np.arange(data.n_poses), outliers)
    chooses = settings.prior == "tolerance" and settings.prior_scale == "evidence"
    terms = inputs.with_families(chosen) if chosen else None
    if fit.result.correction is None and (requested == "auto" or chooses):
        if requested == "auto":
            tell("choosing the term families the data support", FIT_SHARE / 2)
            chosen, selection, model_fit = _select_terms(data.subset(kept), settings, layout,
                                                         inputs, fit)
            terms = inputs.with_families(chosen) if chosen else None
        else:
            model_fit = _fit(data.subset(kept), settings, layout, None, terms=terms, start=fit)
        factors = None if model_fit.scale is None else dict(model_fit.scale.factors)
        fit = _fit(data, settings, layout, None, terms=terms, start=fit, factors=factors)
        fit.scale = fit.scale or model_fit.scale
        screening, flagged = _screen(fit, settings, from_values=model_fit.values)
    elif terms is not None:
        fit = _fit(data, settings, layout, None, terms=terms, start=fit)
        screening, flagged = _screen(fit, settings)
    return _Model(fit, flagged, screening, terms, selection)


def calibrate(data: PoseData, settings: Settings = Settings(), *,
              progress: Progress | None = None) -> Calibration:
    """Identify the robot's parameters from measured poses (see the module docstring);
    `progress(text, fraction)` hears each stage as it starts."""
    tell = progress or (lambda text, fraction: None)
    check_settings(data, settings)
    layout = ParameterLayout.for_robot(load_robot(settings.robot))
    start = time.perf_counter()
    if data.approach is None:  # the approach of each pose, from the whole collection's order
        data = replace(data, approach=term_families.approach_signs(data.joints_deg,
                                                                   settings.approach))
    measured = data
    data, drift = remove_drift(data)
    chosen = _choose_model(data, settings, layout, tell)
    fit, flagged, terms = chosen.fit, chosen.flagged, chosen.terms
    model, held, condition = fit.model, fit.held, fit.condition_number
    # --keep-outliers: reported (outlier_share, blocks, warnings), not excluded
    outliers = flagged if settings.exclude_outliers else np.array([], int)
    used = data
    if outliers.size:
        used = data.subset(np.setdiff1d(np.arange(data.n_poses), outliers))
        fit = _fit(used, settings, layout, fit.problem.free, terms=terms, start=fit)
        if settings.prior == "tolerance":
            condition = fit.condition_number  # of the MAP problem actually solved
    kept = np.setdiff1d(np.arange(data.n_poses), outliers)
    if drift.found and fit.result.correction is None:
        fit, drift = _joint_drift_fit(fit, measured.subset(kept), drift, settings)
        data = drift_fit.corrected(measured, drift)
        used = data.subset(kept)
    elapsed = time.perf_counter() - start
    residuals_before = model.predict(fit.base_values) - data.length_mm  # the anchor fit in use
    residuals_after = model.predict(fit.values) - data.length_mm
    if fit.result.correction is not None:
        residuals_after = residuals_after + fit.result.correction.predict_mm(data.joints_deg)
    cv_residuals = None
    if settings.cv_folds:
        cv_residuals = cross_validate(used, settings, layout, fit.problem.free, fit, progress)
    adequacy = _adequacy(fit, used, settings, layout, drift)
    extra = {"settings": settings_json(settings), "prior": _prior_json(settings, layout, fit),
             **robust.screening_json(flagged, data.n_poses, settings.loss, chosen.screening,
                                     excluded=settings.exclude_outliers),
             "drift": drift.to_json(), "adequacy": adequacy,
             "terms": _terms_json(fit, terms, chosen.selection)}
    if not adequacy["adequate"] and adequacy["chi2_per_dof"] is not None:
        extra["warnings"] = [*extra["warnings"], adequacy["message"]]
    inliers = np.setdiff1d(np.arange(data.n_poses), outliers)
    return _calibration(settings, layout, fit, held, data.n_poses, {
        "before": length_metrics(residuals_before[inliers]),
        "after": length_metrics(residuals_after[inliers]),
        "cv": None if cv_residuals is None else length_metrics(cv_residuals),
    }, (residuals_before, residuals_after, cv_residuals), outliers, condition, elapsed,
        Envelope.from_joints(used.joints_deg), extra, measured)


def _calibration(settings: Settings, layout: ParameterLayout, fit: Fit, held: dict[int, Held],
                 n_poses: int, metrics: dict, residuals: tuple, outliers: np.ndarray,
                 condition: float, elapsed: float, envelope: Envelope, extra: dict,
                 measured: PoseData) -> Calibration:
    """The Calibration of the final fit: which parameters it identified, their sigmas, the
    prior as given and as the data scaled it; the file `measured` came from and the
    provenance beside it."""
    problem, result, model = fit.problem, fit.result, fit.model
    n_values = model.n_values
    identified, held = _identified(problem.free, result.correction, held, n_values)
    sigma = np.full(n_values, np.nan)
    sigma[problem.free] = result.sigma[: problem.free.size]  # [kinematics; drift shape]
    tolerance = prior_sigma(layout, settings.geometry_sigma, fit.terms)
    chosen_sigma = tolerance.copy()  # the prior as the data scaled it
    if settings.prior == "tolerance":
        chosen_sigma[problem.free] = problem.prior_sigma[: problem.free.size]
    before, after, cv = residuals
    return Calibration(
        method=settings.method, model=settings.model, robot=settings.robot, n_poses=n_poses,
        values=fit.values, base_values=fit.base_values, sigma=sigma, identified=identified,
        held=held, metrics=metrics, residuals_before_mm=before, residuals_after_mm=after,
        cv_residuals_mm=cv, outliers=[int(i) for i in outliers], condition_number=condition,
        elapsed_s=elapsed, history=result.history, status=result.status,
        message=result.message, correction=result.correction, envelope=envelope,
        prior_sigma=tolerance,
        chosen_prior_sigma=chosen_sigma if settings.prior == "tolerance" else None,
        determined=[determined(chosen_sigma[k], sigma[k]) for k in range(n_values)],
        extra=extra, terms=fit.terms,
        source_sha256=measured.source_sha256, provenance=provenance(measured),
    )


def _prior_json(settings: Settings, layout: ParameterLayout, fit: Fit) -> dict[str, Any]:
    """CAL.json's "prior": its kind, the cable-length sigma used and where it came from,
    the gauge-fixed parameters, where the robot's tolerances came from, and its scale."""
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
        "scale": _scale_json(fit, settings),
    }


def _screen(fit: Fit, settings: Settings, from_values: np.ndarray | None = None
            ) -> tuple[robust.RobustFit | None, np.ndarray]:
    """Step 4's outliers of a fit: (the robust fit, the flagged rows). `from_values`: the
    parameters of a fit of the poses a first screening kept, from which IRLS starts
    (`robust_fit.robust_from`)."""
    residuals = fit.problem.residuals(fit.result.x)
    if settings.loss != "linear" and fit.result.correction is None:
        estimate_sigma = settings.length_sigma_mm is None
        if from_values is not None:
            _, _, screening = robust_from(
                fit.problem, from_values[fit.problem.free], settings.method,
                settings.loss, settings.seed, estimate_sigma=estimate_sigma)  # type: ignore
        else:
            _, _, screening = robust_estimate(
                fit.problem, fit.result, settings.method, settings.loss,  # type: ignore
                settings.seed, estimate_sigma=estimate_sigma)
        return screening, screening.outliers
    return None, robust.outliers_of(residuals, robust.mad_scale(residuals, fit.problem.n_free))


def _term_inputs(settings: Settings, layout: ParameterLayout, fit: Fit) -> TermSet:
    """Every term family's inputs, no family chosen yet: the loads, the cable's pull
    towards the "before" fit's anchor, the configured hook, the approach."""
    anchor = tuple(float(v) for v in fit.base_values[ANCHOR])
    return TermSet((), settings.loads(layout.robot), anchor,  # type: ignore[arg-type]
                   tuple(float(v) for v in settings.hook_mm), settings.approach)  # type: ignore[arg-type]


def _select_terms(data: PoseData, settings: Settings, layout: ParameterLayout, inputs: TermSet,
                  geometric: Fit) -> tuple[tuple[str, ...], dict, Fit]:
    """`auto`: forward selection of the families the data support (`term_select`), on the
    kept poses; the geometric fit of those poses starts every candidate. Returns the
    families, the comparison and the chosen model's fit."""
    base = _fit(data, settings, layout, None, start=geometric)
    available = [f for f in term_families.FAMILY_ORDER
                 if not term_families.unavailable(f, layout.robot, inputs.loads)]
    skipped = {f: term_families.unavailable(f, layout.robot, inputs.loads)
               for f in term_families.FAMILY_ORDER if f not in available}
    score = "log_evidence" if settings.prior == "tolerance" else "bic"

    def fit_of(families: tuple[str, ...], start: Fit) -> tuple[float, Fit] | None:
        try:  # None: the poses are too few for the parameters the families add
            candidate = _fit(data, settings, layout, None,
                             terms=inputs.with_families(families), start=start)
        except TooFewPoses:
            return None
        return _score(candidate, settings), candidate

    chosen, table, best = term_select.forward_selection(
        tuple(available), (_score(base, settings), base), fit_of)
    return chosen, {"requested": "auto", "score": score,
                    "threshold": term_select.THRESHOLD, "n_poses": data.n_poses,
                    "comparison": table, "unavailable": skipped}, best


def _score(fit: Fit, settings: Settings) -> float:
    """What `auto` maximises: ln E with the prior, -BIC / 2 without one."""
    if settings.prior == "tolerance":
        return evidence_of(fit)
    r = fit.problem.residuals(fit.result.x)
    n = r.size
    return float(-0.5 * (n * np.log(max(float(r @ r), 1e-18) / n) + fit.problem.n_free * np.log(n)))


def _scale_json(fit: Fit, settings: Settings) -> dict:
    """CAL.json `prior.scale`: the factors, how they were chosen, and the evidence's curve."""
    if settings.prior != "tolerance":
        return {"method": "none (no prior)"}
    if fit.scale is None:
        return {"method": "fixed", "factors": {}}
    groups = scale_groups(fit.problem, fit.terms)
    problem, x = fit.problem, fit.result.x
    r, jac = problem.residuals_and_jacobian(x)
    r_m = scale_fit.linearised(r, jac, x, problem.prior_mean)
    base = problem.unscaled_prior_sigma[: jac.shape[1]]
    return {
        "method": "type-II maximum likelihood: the Laplace evidence of the linearised model "
                  "at the MAP estimate, MacKay's fixed point (station.identify.prior_scale)",
        "factors": {g: float(v) for g, v in sorted(fit.scale.factors.items())},
        "bounds": list(scale_fit.SCALE_BOUNDS),
        "log_evidence": evidence_of(fit),
        "effective_parameters": fit.scale.gamma,
        "curve": scale_fit.curve(jac, r_m, base, groups[: jac.shape[1]], fit.scale),
        "curve_note": "ln E against each factor, the others at their optimum",
    }


def _adequacy(fit: Fit, used: PoseData, settings: Settings, layout: ParameterLayout,
              drift: DriftFit) -> dict:
    """CAL.json `adequacy` (`station.identify.adequacy`) of the final fit on the kept poses."""
    model = fit.model
    values = fit.values
    r = model.predict(values) - used.length_mm
    if fit.result.correction is not None:
        r = r + fit.result.correction.predict_mm(used.joints_deg)
    def predict(joints_deg: np.ndarray) -> np.ndarray:  # the same poses, other joint readings
        moved = replace(used, joints_deg=joints_deg)
        return cable_model(layout, moved, settings.model, fit.terms).predict(values)

    jac = adequacy_test.joint_reading_jacobian(predict, used.joints_deg)
    readout, resolutions = adequacy_test.readout_variance(
        settings.model, used.joints_deg, used.cartesian_mm, used.length_mm, jac)
    gamma = (fit.problem.effective_parameters(fit.result.x) if fit.problem.has_prior
             else float(fit.problem.n_free))
    sensor = adequacy_test.SensorNoise(settings.sensor_sigma_mm, settings.sensor_sigma_source)
    visits = drift.noise_mm if drift.n_visits else None
    return adequacy_test.assess(r, gamma, sensor, layout.robot.repeatability_mm, readout,
                                resolutions, visits, drift.n_visits)


def _terms_json(fit: Fit, terms: TermSet | None, selection: dict) -> dict:
    """CAL.json `terms`: the families used (their parameters are in `parameters[]`), their
    inputs, how they were chosen, and whether the poses identify each parameter beside
    the geometric base set ("" or why not)."""
    doc = {"families": [] if terms is None else list(terms.families), "selection": selection}
    if terms is not None:
        doc.update(terms.to_json())
        doc["identifiability"] = term_identifiability(fit)
    return doc


def _identified(free: np.ndarray, correction: Any, held: dict[int, Held], n_values: int
                ) -> tuple[np.ndarray, dict[int, Held]]:
    """Which parameters the data identified, and why each other one is held. A
    non-parametric correction (rbf) leaves the kinematics at the "before" fit: only the
    nuisance parameters are identified, the others are held by the correction."""
    identified = np.zeros(n_values, bool)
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
        "terms": settings.terms if settings.terms == "auto" else list(settings.terms),
        "prior_scale": settings.prior_scale,
        "approach": settings.approach,
        "payload_kg": settings.payload_kg,
        "payload_com_mm": [float(v) for v in settings.payload_com_mm],
        "cable_force_n": [float(v) for v in settings.cable_force_n],
        "cable_range_mm": [float(v) for v in settings.cable_range_mm],
        "sensor_sigma_mm": settings.sensor_sigma_mm,
        "sensor_sigma_source": settings.sensor_sigma_source,
    }


def prior_settings_from_json(doc: dict) -> dict:
    """The prior's Settings fields from a recorded settings dict (`settings_json`, or
    dataclasses.asdict of Settings). Records from before the prior existed were made
    without one: prior "none"; from before the robust fit, with the plain one: loss
    "linear" (their capped z-score screening is gone); from before the term families and
    the data-chosen prior scale: no terms, the prior scale "fixed"."""
    sigma = doc.get("geometry_sigma")
    length = doc.get("length_sigma_mm")
    terms = doc.get("terms", [])
    sensor = doc.get("sensor_sigma_mm")
    return {
        "loss": str(doc.get("loss", "linear")),
        "prior": str(doc.get("prior", "none")),
        "terms": "auto" if terms == "auto" else tuple(str(f) for f in terms or ()),
        "prior_scale": str(doc.get("prior_scale", "fixed")),
        "approach": str(doc.get("approach", "row order")),
        "payload_kg": float(doc.get("payload_kg", 0.0)),
        "payload_com_mm": tuple(float(v) for v in doc.get("payload_com_mm", (0.0, 0.0, 0.0))),
        "cable_force_n": tuple(float(v) for v in doc.get("cable_force_n", (0.0, 0.0))),
        "cable_range_mm": tuple(float(v) for v in doc.get("cable_range_mm", (100.0, 1000.0))),
        "sensor_sigma_mm": None if sensor is None else float(sensor),
        "sensor_sigma_source": str(doc.get("sensor_sigma_source", "not known")),
        "length_sigma_mm": None if length is None else float(length),
        "geometry_sigma": GeometrySigma()
        if not sigma
        else GeometrySigma(
            float(sigma["anchor_mm"]), float(sigma["hook_mm"]), float(sigma["cable_zero_mm"])
        ),
    }
