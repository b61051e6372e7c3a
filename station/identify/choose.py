"""Step 4 and the model's choice: screening the poses for outliers, the term families
(`auto`: forward selection by the evidence, `station.identify.term_select`) and the
prior's scale chosen on the poses the screening keeps.

Outliers (`loss` tukey, the default, or huber): IRLS from the fit of step 3 gives the
MAP M-estimate of `station.identify.robust_fit` (Huber then Tukey weights at the MAD
scale, the prior rows unweighted); the outliers are the poses its final weights reject,
with no cap, and runs of them are reported as blocks. With `loss` linear (the paper's)
the same rule flags poses of the fit of step 3.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from station.errors import StationError
from station.identify import prior_scale as scale_fit
from station.identify import robust, term_select
from station.identify.crossval import FIT_SHARE, Progress
from station.identify.fit import Fit, TooFewPoses, evidence_of, fit_poses
from station.identify.robust_fit import robust_estimate, robust_from
from station.identify.settings import PriorScale, Settings
from station.model.data import PoseData
from station.model.parameters import ANCHOR, ParameterLayout
from station.model.terms import families as term_families
from station.model.terms.termset import TermSet


@dataclass
class ChosenModel:
    """Steps 1-4 with the model chosen: the fit (of the kept poses once outliers are out),
    the flagged rows and the screening that found them, the term families, how they were
    chosen, and the settings they were chosen with."""

    fit: Fit
    flagged: np.ndarray
    screening: robust.RobustFit | None
    terms: TermSet | None
    selection: dict
    settings: Settings  # those it was chosen with: the prior's scale fixed when pushed


@dataclass
class _Screened:
    """Steps 1-4 at the prior as given, before the model is chosen: the fit of every pose
    at scale 1, its screening, the term families' inputs. Both choices of the model start
    from it (at scale 1 the evidence's settings and the fixed tolerances' fit alike)."""

    fit: Fit
    screening: robust.RobustFit | None
    flagged: np.ndarray
    inputs: TermSet


def choose_model(data: PoseData, settings: Settings, layout: ParameterLayout, tell: Progress
                 ) -> ChosenModel:
    """Steps 1-4 at the prior as given (scale 1), then, on the poses that screening keeps,
    the term families (`auto`) and the prior's scale (a block of gross errors would bend
    the evidence's choice of the scale), and step 4 again with the model they make, from
    that model's answer. When the evidence pushes the prior's scale past its hyperprior
    (`pushed_scale`: it absorbs an error the model lacks, and would choose the families
    and outliers for bent parameters), they are chosen again at the tolerances as they
    stand, from the same fit at scale 1 (`ChosenModel.settings` says which; the final stage
    still weighs the evidence's scale as a candidate). tell(text, fraction): each stage as
    it starts."""
    first = _screened(data, settings, layout, tell)
    chosen = _choose(data, settings, layout, tell, first, stop_if_pushed=settings.chooses_scale)
    if chosen is None:
        tell("the data push the prior's scale past its hyperprior: choosing the model at "
             "the tolerances as they stand", FIT_SHARE / 2)
        chosen = _choose(data, replace(settings, prior_scale=PriorScale.FIXED), layout, tell,
                         first, stop_if_pushed=False)
        assert chosen is not None
    return chosen


def _screened(data: PoseData, settings: Settings, layout: ParameterLayout, tell: Progress
              ) -> _Screened:
    tell(f"fitting {settings.method} to the {data.n_poses} poses", 0.0)
    fit = fit_poses(data, settings, layout, None, factors={})
    if settings.loss.is_robust:
        tell(f"screening the poses for outliers ({settings.loss} loss)", FIT_SHARE / 3)
    screening, flagged = screen(fit, settings)
    return _Screened(fit, screening, flagged, term_inputs(settings, layout, fit))


def _choose(data: PoseData, settings: Settings, layout: ParameterLayout, tell: Progress,
            first: _Screened, *, stop_if_pushed: bool) -> ChosenModel | None:
    """The model chosen from `first` (`choose_model`); None, as soon as it shows, when
    `stop_if_pushed` and the evidence pushed the prior's scale."""
    requested = settings.terms
    fit, screening, flagged, inputs = first.fit, first.screening, first.flagged, first.inputs
    selection: dict = {"requested": requested.to_json()}
    chosen: tuple[str, ...] = () if requested.auto else requested.families
    for name in chosen:
        why = term_families.unavailable(name, layout.robot, inputs.loads)
        if why:
            raise StationError(f"--terms {name}: {why}")
    outliers = flagged if settings.exclude_outliers else np.array([], int)
    kept = np.setdiff1d(np.arange(data.n_poses), outliers)
    terms = inputs.with_families(chosen) if chosen else None
    if not settings.method.is_correction and (requested.auto or settings.chooses_scale):
        if requested.auto and stop_if_pushed and _richest_pushes(data.subset(kept), settings,
                                                                 layout, inputs, fit):
            return None
        if requested.auto:
            tell("choosing the term families the data support", FIT_SHARE / 2)
            chosen, selection, model_fit = select_terms(data.subset(kept), settings, layout,
                                                        inputs, fit)
            terms = inputs.with_families(chosen) if chosen else None
        else:
            model_fit = fit_poses(data.subset(kept), settings, layout, None, terms=terms,
                                  start=fit)
        if stop_if_pushed and model_fit.scale is not None and _pushed(model_fit.scale, layout):
            return None  # the fit below keeps this scale: it would be pushed too
        if kept.size == data.n_poses and model_fit.scale is None:
            fit = model_fit  # the poses it was fitted to are all of them: the same fit
        else:
            factors = None if model_fit.scale is None else dict(model_fit.scale.factors)
            fit = fit_poses(data, settings, layout, None, terms=terms, start=fit,
                            factors=factors)
            fit.scale = fit.scale or model_fit.scale
        screening, flagged = screen(fit, settings, from_values=model_fit.values)
    elif terms is not None:
        fit = fit_poses(data, settings, layout, None, terms=terms, start=fit)
        screening, flagged = screen(fit, settings)
    if stop_if_pushed and fit.scale is not None and _pushed(fit.scale, layout):
        return None
    return ChosenModel(fit, flagged, screening, terms, selection, settings)


def _richest_pushes(data: PoseData, settings: Settings, layout: ParameterLayout,
                    inputs: TermSet, start: Fit) -> bool:
    """Whether the evidence pushes the kinematics' own groups (the DH lengths or angles)
    beyond the hyperprior even with every available term family (the kept poses `data`,
    from `start`): then no family explains the error those tolerances absorb, and the
    families the forward selection would keep at that scale are not needed to know it
    (`choose_model` chooses them at the tolerances as they stand). A family's own factor
    does not count: one the data do not need shrinks towards zero (`term_select`). False
    when the richest model cannot be fitted (too few poses)."""
    families = tuple(f for f in term_families.FAMILY_ORDER
                     if not term_families.unavailable(f, layout.robot, inputs.loads))
    terms = inputs.with_families(families) if families else None
    try:
        richest = fit_poses(data, settings, layout, None, terms=terms, start=start)
    except TooFewPoses:
        return False
    if richest.scale is None:
        return False
    kinematic = {g: v for g, v in richest.scale.factors.items()
                 if g in (scale_fit.LENGTHS, scale_fit.ANGLES)}
    return bool(scale_fit.pushed_factors(kinematic, layout.robot.prior_scale.log_sigma))


def _pushed(scale: scale_fit.ScaleFit, layout: ParameterLayout) -> bool:
    """Whether the evidence put some group's factor beyond PUSH_SIGMAS hyperprior sigmas
    (`prior_scale.pushed_factors`): an error source the model lacks."""
    return bool(scale_fit.pushed_factors(scale.factors, layout.robot.prior_scale.log_sigma))


def screen(fit: Fit, settings: Settings, from_values: np.ndarray | None = None
           ) -> tuple[robust.RobustFit | None, np.ndarray]:
    """Step 4's outliers of a fit: (the robust fit, the flagged rows). `from_values`: the
    parameters of a fit of the poses a first screening kept, from which IRLS starts
    (`robust_fit.robust_from`)."""
    residuals = fit.problem.residuals(fit.result.x)
    if settings.loss.is_robust and not settings.method.is_correction:
        estimate_sigma = settings.length_sigma_mm is None
        if from_values is not None:
            _, _, screening = robust_from(
                fit.problem, from_values[fit.problem.free], settings.method,
                settings.loss, settings.seed, estimate_sigma=estimate_sigma)
        else:
            _, _, screening = robust_estimate(
                fit.problem, fit.result, settings.method, settings.loss,
                settings.seed, estimate_sigma=estimate_sigma)
        return screening, screening.outliers
    return None, robust.outliers_of(residuals, robust.mad_scale(residuals, fit.problem.n_free))


def term_inputs(settings: Settings, layout: ParameterLayout, fit: Fit) -> TermSet:
    """Every term family's inputs, no family chosen yet: the loads, the cable's pull
    towards the "before" fit's anchor, the configured hook, the approach."""
    anchor = tuple(float(v) for v in fit.base_values[ANCHOR])
    return TermSet((), settings.loads(layout.robot), anchor,  # type: ignore[arg-type]
                   tuple(float(v) for v in settings.hook_mm),  # type: ignore[arg-type]
                   settings.approach.value)


def select_terms(data: PoseData, settings: Settings, layout: ParameterLayout, inputs: TermSet,
                 geometric: Fit) -> tuple[tuple[str, ...], dict, Fit]:
    """`auto`: forward selection of the families the data support (`term_select`), on the
    kept poses; the geometric fit of those poses starts every candidate. Returns the
    families, the comparison and the chosen model's fit."""
    base = fit_poses(data, settings, layout, None, start=geometric)
    available = [f for f in term_families.FAMILY_ORDER
                 if not term_families.unavailable(f, layout.robot, inputs.loads)]
    skipped = {f: term_families.unavailable(f, layout.robot, inputs.loads)
               for f in term_families.FAMILY_ORDER if f not in available}
    score = "log_evidence" if settings.has_prior else "bic"

    def fit_of(families: tuple[str, ...], start: Fit) -> tuple[float, Fit] | None:
        try:  # None: the poses are too few for the parameters the families add
            candidate = fit_poses(data, settings, layout, None,
                                  terms=inputs.with_families(families), start=start)
        except TooFewPoses:
            return None
        return model_score(candidate, settings), candidate

    chosen, table, best = term_select.forward_selection(
        tuple(available), (model_score(base, settings), base), fit_of)
    return chosen, {"requested": "auto", "score": score,
                    "threshold": term_select.THRESHOLD, "n_poses": data.n_poses,
                    "comparison": table, "unavailable": skipped}, best


def model_score(fit: Fit, settings: Settings) -> float:
    """What `auto` maximises: ln E with the prior, -BIC / 2 without one."""
    if settings.has_prior:
        return evidence_of(fit)
    r = fit.problem.residuals(fit.result.x)
    n = r.size
    return float(-0.5 * (n * np.log(max(float(r @ r), 1e-18) / n) + fit.problem.n_free * np.log(n)))
