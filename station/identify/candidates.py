r"""The final estimate: the discrepancy kept apart, the prior's scale chosen for extrapolation.

After the model is chosen (families, outliers), the MAP estimate is solved once more for
each candidate prior scale:

- `evidence`: every group's factor chosen by the evidence under the groups' log-normal
  hyperprior (`prior_scale`), with sigma_L;
- `fixed`: the robot file's tolerances as they stand (factors 1), sigma_L by the evidence;
- each of the two with the model discrepancy (`station.identify.discrepancy`) fitted to
  its residuals, when the evidence earns one: the same physical parameters, their
  predictions plus what the physical model misses near the measured poses. The physical
  fit itself never takes the discrepancy's covariance: on RobotCali's real poses a fit
  that did extrapolated worse (a smooth discrepancy takes the structure the parameters
  need beyond the data; Brynjarsdottir & O'Hagan 2014 on the confounding).

Each is scored on a leave-region-out cross-validation (`discrepancy.region_folds`: the
tails of joints 1-3 held out, predicted from the central 80 %), as the ratio of its
held-out RMSE to that of the nominal kinematics (anchor and cable zero fitted on the
same training poses): how the calibration extrapolates, which a 10-fold CV does not see
(Roberts et al., "Cross-validation strategies for data with temporal, spatial,
hierarchical, or phylogenetic structure", Ecography 40, 2017). A candidate whose
parameters lie beyond PRIOR_SIGMAS tolerances of nominal (the certificate's
parameters rule) is implausible; the chosen one is the plausible candidate with the
smallest mean region ratio (`evidence` on a tie), or, when none is plausible, the one
with the fewest implausible parameters. The 10-fold CV of the chosen one is then that
of its generalised least-squares fit, the folds predicted with the discrepancy.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np

from station.identify import discrepancy as gp
from station.identify.base_set import NUISANCE
from station.identify.fit import Fit, scale_groups
from station.identify.problem import Problem
from station.identify.settings import PriorScale, Settings
from station.model.data import PoseData
from station.model.discrepancy import Discrepancy
from station.model.plausibility import PRIOR_SIGMAS, within_prior

RATIO_TIE = 0.02  # region ratios this close count as a tie (evidence preferred)
TIE_FOLDS = 10  # the k-fold CV that decides whether the chosen fit adds its discrepancy
EVIDENCE, FIXED = "evidence", "fixed"
WITH = " + discrepancy"
SCALES = (EVIDENCE, FIXED)


@dataclass(frozen=True)
class RegionScore:
    """One leave-region-out fold: the held-out RMSE of the candidate and of nominal, mm."""

    name: str
    n_poses: int
    rmse_mm: float
    nominal_rmse_mm: float

    @property
    def ratio(self) -> float:
        return self.rmse_mm / self.nominal_rmse_mm if self.nominal_rmse_mm > 0 else np.inf

    def to_json(self) -> dict[str, Any]:
        return {"held_out": f"{self.name} tails", "n_poses": self.n_poses,
                "rmse_mm": self.rmse_mm, "nominal_rmse_mm": self.nominal_rmse_mm,
                "ratio": self.ratio}


@dataclass
class Candidate:
    """One prior scale's final fit and its scores."""

    label: str
    hyper: gp.Hyper  # the physical fit's (no discrepancy)
    x: np.ndarray
    prior_sigma: np.ndarray  # the free parameters' prior sigmas as scaled
    implausible: list[str]
    region: list[RegionScore] = field(default_factory=list)
    predict: gp.Hyper | None = None  # the discrepancy its predictions add (None: none)
    physical_rmse_mm: float | None = None  # in-sample RMSE of the physical model alone

    @property
    def mean_ratio(self) -> float:
        return float(np.mean([s.ratio for s in self.region])) if self.region else np.nan

    @property
    def max_ratio(self) -> float:
        return float(np.max([s.ratio for s in self.region])) if self.region else np.nan

    def to_json(self) -> dict[str, Any]:
        found = self.predict
        return {"factors": dict(sorted(self.hyper.factors.items())),
                "length_sigma_mm": self.hyper.length_sigma_mm,
                "discrepancy_amplitude_mm": 0.0 if found is None else found.amplitude_mm,
                "discrepancy_length_scale_deg": 0.0 if found is None
                else found.length_scale_deg,
                "discrepancy_noise_mm": None if found is None else found.length_sigma_mm,
                "physical_rmse_mm": self.physical_rmse_mm,
                "implausible": list(self.implausible),
                "region_out": [s.to_json() for s in self.region],
                "region_out_mean_ratio": self.mean_ratio,
                "region_out_max_ratio": self.max_ratio}


@dataclass
class FinalChoice:
    """The candidates, the one chosen and why, and what it brings with it."""

    chosen: Candidate
    candidates: list[Candidate]
    reason: str
    discrepancy: Discrepancy | None
    sigma: np.ndarray  # posterior sigma of the free parameters (GLS, Laplace)
    cv_residuals_mm: np.ndarray | None
    hyper_log_sigma: float | None = None  # tau of the groups' hyperprior

    def to_json(self) -> dict[str, Any]:
        return {"method": "leave-region-out cross-validation (the tails of joints 1-3 "
                          "held out) among the candidate prior scales; implausible "
                          f"parameters (beyond {PRIOR_SIGMAS:g} tolerances) excluded",
                "chosen": self.chosen.label, "reason": self.reason,
                "candidates": {c.label: c.to_json() for c in self.candidates}}


def applicable(problem: Problem) -> bool:
    """Whether the final stage runs: a plain MAP problem (no whitened drift rows, no
    per-reading weights) of at most `discrepancy.MAX_POSES` poses."""
    return (type(problem) is Problem and problem.has_prior and problem.root_weight is None
            and problem.n_poses <= gp.MAX_POSES)


def _prior_sigma(problem: Problem, groups: list[str | None], factors: dict[str, float]
                 ) -> np.ndarray:
    scale = np.array([1.0 if g is None else float(factors.get(g, 1.0)) for g in groups])
    return problem.unscaled_prior_sigma * scale


def _implausible(problem: Problem, x: np.ndarray, groups: list[str | None],
                 names: list[str]) -> list[str]:
    """The scaled parameters beyond the certificate's parameters rule (`within_prior`)."""
    deviation = x - problem.prior_mean
    return [names[k] for k, g in enumerate(groups)
            if g is not None and not within_prior(deviation[k], problem.unscaled_prior_sigma[k])]


def _candidate(label: str, problem: Problem, x: np.ndarray, groups: list[str | None],
               names: list[str], joints_deg: np.ndarray, start: dict[str, float],
               tau: float | None, sigma_mm: float, fixed_sigma: bool) -> Candidate:
    """One prior scale's physical GLS fit: its hyperparameters chosen on the linearisation
    at x, the fit refitted, chosen again at its answer and refitted."""
    fixed = label == FIXED

    def hyper_at(at: np.ndarray, factors: dict[str, float], sigma: float) -> gp.Hyper:
        return gp.choose_hyper(problem, at, groups, factors, tau, sigma,
                               fixed_factors=fixed, fixed_sigma=fixed_sigma)

    hyper = hyper_at(x, start, sigma_mm)
    x = gp.refit(problem, x, hyper, joints_deg, _prior_sigma(problem, groups, hyper.factors))
    hyper = hyper_at(x, hyper.factors, hyper.length_sigma_mm)
    sigma = _prior_sigma(problem, groups, hyper.factors)
    x = gp.refit(problem, x, hyper, joints_deg, sigma)
    r = gp.fitted_residuals(problem, x)
    return Candidate(label, hyper, x, sigma, _implausible(problem, x, groups, names),
                     physical_rmse_mm=float(np.sqrt(np.mean(r**2))))


def _with_discrepancy(candidate: Candidate, problem: Problem, joints_deg: np.ndarray,
                      fixed_sigma: bool) -> Candidate | None:
    """The candidate's predictions with the discrepancy its residuals earn (None: none)."""
    found = gp.discrepancy_hyper(gp.fitted_residuals(problem, candidate.x), joints_deg,
                                 candidate.hyper.length_sigma_mm, fixed_sigma)
    if not found.has_discrepancy:
        return None
    return Candidate(candidate.label + WITH, candidate.hyper, candidate.x,
                     candidate.prior_sigma, candidate.implausible, predict=found,
                     physical_rmse_mm=candidate.physical_rmse_mm)


def _score(candidates: list[Candidate], problem: Problem, joints_deg: np.ndarray,
           nuisance: np.ndarray, nominal: dict[str, np.ndarray],
           insides: dict[bytes, np.ndarray]) -> None:
    """Leave-region-out scores of candidates that share one physical fit (a candidate and
    its discrepancy twin: each fold fitted once); nominal's held-out residuals and the
    folds' envelopes (`insides`) cached."""
    first = candidates[0]
    for name, test in gp.region_folds(joints_deg):
        held = gp.held_out(problem, first.x, first.hyper, joints_deg, first.prior_sigma,
                           [test], tuple(c.predict for c in candidates), insides)
        if name not in nominal:
            nominal[name] = gp.nominal_held_out(problem, joints_deg, nuisance, test)
        for candidate, residual in zip(candidates, held, strict=True):
            candidate.region.append(RegionScore(name, int(test.size),
                                                float(np.sqrt(np.mean(residual[test]**2))),
                                                float(np.sqrt(np.mean(nominal[name] ** 2)))))


def _pick(candidates: list[Candidate]) -> tuple[Candidate, str]:
    plausible = [c for c in candidates if not c.implausible]
    if not plausible:
        best = min(candidates, key=lambda c: (len(c.implausible), c.mean_ratio))
        return best, (f"no candidate is plausible; {best.label} has the fewest parameters "
                      f"beyond {PRIOR_SIGMAS:g} tolerances ({', '.join(best.implausible)})")
    best = min(plausible, key=lambda c: c.mean_ratio)
    first = plausible[0]
    if best is not first and best.mean_ratio >= first.mean_ratio - RATIO_TIE:
        best = first
    others = [c for c in candidates if c is not best]
    why = [f"{c.label}: " + (f"implausible ({', '.join(c.implausible)})" if c.implausible
                             else f"region-out mean ratio {c.mean_ratio:.3f}")
           for c in others]
    return best, (f"{best.label}: region-out mean ratio {best.mean_ratio:.3f} to nominal"
                  + ("; " + "; ".join(why) if why else ""))


def choose_final(problem: Problem, x: np.ndarray, groups: list[str | None], names: list[str],
                 joints_deg: np.ndarray, start: dict[str, float], tau: float | None,
                 nuisance: np.ndarray, *, scale_by_evidence: bool, cv_folds: int = 0,
                 seed: int = 0, fixed_sigma: bool = False) -> FinalChoice:
    """The candidates (module docstring) from the MAP estimate x of `problem` (free
    parameter `names`, their scale `groups`, the positions `nuisance` of the anchor and
    cable zero), the chosen one, its discrepancy, posterior sigma and 10-fold CV."""
    joints = np.asarray(joints_deg, float)
    nominal: dict[str, np.ndarray] = {}
    insides: dict[bytes, np.ndarray] = {}  # the region folds' envelopes, for both pairs
    sigma_mm = float(problem.length_sigma_mm)
    candidates: list[Candidate] = []
    for label in SCALES if scale_by_evidence else (FIXED,):
        physical = _candidate(label, problem, x, groups, names, joints, start, tau, sigma_mm,
                              fixed_sigma)
        twin = _with_discrepancy(physical, problem, joints, fixed_sigma)
        pair = [physical] if twin is None else [physical, twin]
        _score(pair, problem, joints, nuisance, nominal, insides)
        candidates += pair
    chosen, reason = _pick(candidates)
    folds = list(np.array_split(np.random.default_rng(seed).permutation(problem.n_poses),
                                max(cv_folds, TIE_FOLDS)))
    cv = None
    twins = [c for c in candidates if c.x is chosen.x]
    if len(twins) == 2:  # the discrepancy only adds where the region-out tails cannot tell
        held = gp.held_out(problem, chosen.x, chosen.hyper, joints, chosen.prior_sigma, folds,
                           tuple(c.predict for c in twins))
        scores = {c.label: r for c, r in zip(twins, held, strict=True)}
        rmse = {label: float(np.sqrt(np.mean(r**2))) for label, r in scores.items()}
        best = min(twins, key=lambda c: rmse[c.label])
        if best is not chosen:
            reason += (f"; {best.label} in its place: the same parameters, 10-fold CV "
                       f"{rmse[best.label]:.4f} mm against {rmse[chosen.label]:.4f}")
            chosen = best
        cv = scores[chosen.label] if cv_folds else None
    elif cv_folds:
        cv = gp.held_out(problem, chosen.x, chosen.hyper, joints, chosen.prior_sigma, folds,
                         (chosen.predict,))[0]
    found = (None if chosen.predict is None
             else gp.conditioned(problem, chosen.x, chosen.predict, joints))
    return FinalChoice(chosen, candidates, reason, found,
                       gp.posterior_sigma(problem, chosen.x, chosen.hyper, joints,
                                          chosen.prior_sigma), cv, tau)


def final_stage(fit: Fit, used: PoseData, settings: Settings) -> tuple[Fit, FinalChoice | None]:
    """The fit of the kept poses `used` replaced by the chosen candidate's (module
    docstring), with its discrepancy, prior scale and sigma_L; unchanged (and None) when the
    stage does not apply (no prior, a correction method, a flight, drift rows)."""
    problem = fit.problem
    if not settings.has_prior or settings.method.is_correction or not applicable(problem):
        return fit, None
    layout = problem.model.layout
    groups = scale_groups(problem, fit.terms)
    names = [*layout.names, *([] if fit.terms is None else fit.terms.names)]
    free_names = [names[k] for k in problem.free]
    nuisance = np.flatnonzero(np.isin(problem.free, NUISANCE))
    start = {} if fit.scale is None else dict(fit.scale.factors)
    final = choose_final(problem, fit.result.x, groups, free_names, used.joints_deg, start,
                         layout.robot.prior_scale.log_sigma, nuisance,
                         scale_by_evidence=settings.prior_scale is PriorScale.EVIDENCE,
                         cv_folds=settings.cv_folds, seed=settings.seed,
                         fixed_sigma=settings.length_sigma_mm is not None)
    chosen = final.chosen
    scale = np.array([1.0 if g is None else chosen.hyper.factors.get(g, 1.0) for g in groups])
    solved = problem.with_prior_scale(scale).with_length_sigma(chosen.hyper.length_sigma_mm)
    result = replace(fit.result, x=chosen.x, sigma=final.sigma,
                     residuals_mm=solved.residuals(chosen.x))
    found = None
    if fit.scale is not None:
        found = replace(fit.scale, factors=dict(chosen.hyper.factors),
                        length_sigma_mm=chosen.hyper.length_sigma_mm)
    return replace(fit, problem=solved, result=result, scale=found,
                   discrepancy=final.discrepancy), final
