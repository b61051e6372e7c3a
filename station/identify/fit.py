"""Steps 1-3 of the identification: "before", the free parameters, the estimator, and with
the tolerance prior the MAP fit with sigma_L and the prior's scale chosen by the data.

1. "Before": nominal kinematics, only the cable anchor P0 and cable zero l0 fitted. The
   start comes from the linear form of |P_i - P0| = L_i - l0:
   L_i^2 - |P_i|^2 = -2 P_i.P0 + 2 l0 L_i + (|P0|^2 - l0^2), then LM (`slm`) on (P0, l0).
2. Free parameters. With the tolerance prior (MAP; `station.identify.prior`): all but the
   six exact gauge freedoms, fixed by convention. Without a prior (the paper's
   unregularised least squares): the base set (`station.identify.base_set`).
3. The chosen estimator on the free parameters, from "before". With the prior, the
   cable-length sigma sigma_L that weighs the data against the prior is configured or
   estimated: sigma_L^2 = RSS / (N - gamma), gamma the effective number of parameters
   the data fit (`Problem.effective_parameters`), iterated to a fixed point (MacKay,
   "Bayesian interpolation", Neural Computation 1992), each round warm-started; the
   prior's scale (`prior_scale` evidence: one factor for the DH lengths, one for the DH
   angles and one per term family) by type-II maximum likelihood with sigma_L
   (`station.identify.prior_scale`). Without the prior the base set is re-decided at the
   estimate (keeping what is free); if it grew, the estimator runs again from there.
"""

from __future__ import annotations

import time
from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from station.errors import StationError
from station.identify import prior_scale as scale_fit
from station.identify.base_set import NUISANCE, base_set
from station.identify.methods import get_estimator, slm
from station.identify.prior import GeometrySigma, gauge_fixed, gauge_held, tolerance_sigma
from station.identify.problem import Evaluations, Problem
from station.identify.result import Result
from station.identify.settings import Method, PriorScale, Settings
from station.model.data import PoseData
from station.model.discrepancy import Discrepancy
from station.model.held import Held
from station.model.measurement import CableModel, ModelKind
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout
from station.model.terms.model import cable_model
from station.model.terms.termset import TermSet

# Estimating sigma_L: start, floor, and the fixed point's relative tolerance and rounds.
LENGTH_SIGMA_START_MM = 0.1
LENGTH_SIGMA_FLOOR_MM = 1e-3
LENGTH_SIGMA_RTOL = 0.05
LENGTH_SIGMA_ROUNDS = 6
SCALE_ROUNDS = 10  # refits while the prior's scale factors settle (within LENGTH_SIGMA_RTOL)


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
    discrepancy: Discrepancy | None = None  # what the physical model cannot explain

    @property
    def values(self) -> np.ndarray:
        return self.problem.values(self.result.x)

    def predict_mm(self, model: CableModel, data: PoseData) -> np.ndarray:
        """The cable lengths this fit predicts on `model` for `data`'s poses, with the
        method's correction (`rbf`) when it has one."""
        predicted = model.predict(self.values)
        if self.result.correction is not None:
            predicted = predicted + self.result.correction.predict_mm(data.joints_deg)
        return predicted

    def residuals_mm(self, model: CableModel, data: PoseData) -> np.ndarray:
        """Predicted minus measured cable lengths of `data` on `model`, with the method's
        correction (`rbf`) when it has one (the physical model: no discrepancy)."""
        r = model.predict(self.values) - data.length_mm
        if self.result.correction is not None:
            r = r + self.result.correction.predict_mm(data.joints_deg)
        return r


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
    problem = Problem(model, measured_mm, NUISANCE, values, np.ones(model.n_values))
    values[NUISANCE] = slm.estimate(problem, values[NUISANCE]).x
    return values


BEFORE_MEMO = 16  # "before" fits remembered (`nominal_before`)
_befores: OrderedDict[bytes, tuple[ParameterLayout, np.ndarray]] = OrderedDict()


def nominal_before(layout: ParameterLayout, data: PoseData, kind: ModelKind,
                   hook_mm: np.ndarray, start: np.ndarray | None = None) -> np.ndarray:
    """`fit_before` of the geometric model of `data` (N_PARAMETERS,). A model with term
    families has its terms at 0 there, where it predicts what the geometric one does to
    the last bit (no joint offsets, the sensor's scale and exit terms 0), so "before" is
    the same for every model of the same poses: the term selection's candidates, and the
    two choices of the model, fit it once (remembered by the poses' content)."""
    hook = np.asarray(hook_mm, float)
    parts = [str(kind).encode(), np.ascontiguousarray(data.joints_deg, float).tobytes(),
             np.ascontiguousarray(data.length_mm, float).tobytes(), hook.tobytes(),
             b"-" if start is None else np.asarray(start, float).tobytes()]
    if data.cartesian_mm is not None:
        parts.append(np.ascontiguousarray(data.cartesian_mm, float).tobytes())
    key = b"|".join(parts)
    found = _befores.get(key)
    if found is not None and found[0] is layout:
        _befores.move_to_end(key)
        return found[1].copy()
    values = fit_before(CableModel(layout, data, kind), data.length_mm, hook, start)
    _befores[key] = (layout, values.copy())
    if len(_befores) > BEFORE_MEMO:
        _befores.popitem(last=False)
    return values


def fit_poses(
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
    evaluations = Evaluations(model)
    begin = None if warm is None else warm.base_values[NUISANCE]
    base_values = np.zeros(model.n_values)  # the term families at 0: nominal
    base_values[:N_PARAMETERS] = nominal_before(layout, data, settings.model,
                                                np.array(settings.hook_mm, float), begin)
    if settings.has_prior:
        return _fit_map(data, settings, layout, free, model, base_values, warm, terms, start,
                        factors, evaluations)
    held: dict[int, Held] = {}
    condition = float("nan")
    fixed_set = free is not None
    if free is None:
        free, held, condition = base_set(layout, data, base_values, terms=terms)
    problem = _problem(model, data, free, base_values, settings, layout, terms=terms,
                       evaluations=evaluations)
    result = get_estimator(settings.method)(problem, problem.x0, seed=settings.seed)
    if not fixed_set and not settings.method.is_correction:
        # Identifiability is local: a parameter with no effect at nominal (the wrist roll
        # when the hook sits on the flange axis) may matter at the estimate. Re-decide the
        # base set there once, keeping what is already free, and refit if it grew.
        estimate = problem.values(result.x)
        grown, grown_held, grown_condition = base_set(layout, data, estimate, keep=free,
                                                          terms=terms)
        if grown.size > free.size:
            free, held, condition = grown, grown_held, grown_condition
            problem = _problem(model, data, free, base_values, settings, layout, terms=terms,
                               evaluations=evaluations)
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
    evaluations: Evaluations | None = None,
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
        method, x0 = settings.method.warm_cv_stage, warm.values[free]
    elif start is not None:  # a nested model's answer, the new families at their mean
        start_sigma = configured or start.problem.length_sigma_mm
        begin = base_values.copy()
        begin[: start.values.size] = start.values
        method, x0 = settings.method.gauss_newton_stage, begin[free]
    problem = _problem(
        model, data, free, base_values, settings, layout, length_sigma_mm=start_sigma,
        terms=terms, evaluations=evaluations,
    )
    groups = None
    factors: dict[str, float] = {}
    kept_scale = None
    if settings.prior_scale is PriorScale.EVIDENCE:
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
    condition = condition_number(problem.objective_and_jacobian(result.x)[1])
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
    problem: Problem, method: Method, seed: int = 0, estimate_sigma: bool = True,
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
    result = get_estimator(method, warm=x0 is not None)(
        problem, problem.x0 if x0 is None else x0, seed=seed)
    method = Method(method)
    refine = get_estimator(method.refined_by, warm=True)  # from the last round's answer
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
        refined = method.refined_by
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


def condition_number(jac: np.ndarray) -> float:
    """Condition number of a Jacobian with unit-norm columns (the data alone, no prior)."""
    norms = np.linalg.norm(jac, axis=0)
    norms[norms == 0] = 1.0
    singular = np.linalg.svd(jac / norms, compute_uv=False)
    return float(singular[0] / singular[-1]) if singular[-1] > 0 else float("inf")


def _problem(
    model: CableModel,
    data: PoseData,
    free: np.ndarray,
    base_values: np.ndarray,
    settings: Settings,
    layout: ParameterLayout,
    length_sigma_mm: float | None = None,
    terms: TermSet | None = None,
    evaluations: Evaluations | None = None,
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
        evaluations=evaluations,
    )
