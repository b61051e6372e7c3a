r"""The final estimate: the discrepancy kept apart, the prior's scale chosen for extrapolation.

After the model is chosen (families, outliers), the MAP estimate is solved once more with
the model discrepancy (`station.identify.discrepancy`) for each candidate prior scale:

- `evidence`: every group's factor and the discrepancy's hyperparameters chosen by the
  evidence under the groups' log-normal hyperprior (`prior_scale`);
- `fixed`: the robot file's tolerances as they stand (factors 1), the discrepancy's
  hyperparameters and sigma_L still chosen by the evidence;
- each of the two without the discrepancy as well (the physical model alone).

Each is scored on a leave-region-out cross-validation (`discrepancy.region_folds`: the
tails of joints 1-3 held out, predicted from the central 80 %), as the ratio of its
held-out RMSE to that of the nominal kinematics (anchor and cable zero fitted on the
same training poses): how the calibration extrapolates, which a 10-fold CV does not see
(Roberts et al., "Cross-validation strategies for data with temporal, spatial,
hierarchical, or phylogenetic structure", Ecography 40, 2017). A candidate whose
parameters lie beyond PLAUSIBLE_SIGMAS tolerances of nominal (the certificate's
parameters rule) is implausible; the chosen one is the plausible candidate with the
smallest mean region ratio (`evidence` on a tie), or, when none is plausible, the one
with the fewest implausible parameters. The 10-fold CV of the chosen one is then that
of its generalised least-squares fit, the folds predicted with the discrepancy.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from station.identify import discrepancy as gp
from station.identify.problem import Problem
from station.model.discrepancy import Discrepancy

PLAUSIBLE_SIGMAS = 5.0  # the certificate's parameters rule (certificate.verdict.PRIOR_SIGMAS)
RATIO_TIE = 0.02  # region ratios this close count as a tie (evidence preferred)
EVIDENCE, FIXED = "evidence", "fixed"
WITHOUT = ", no discrepancy"
LABELS = (EVIDENCE, FIXED, EVIDENCE + WITHOUT, FIXED + WITHOUT)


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
    hyper: gp.Hyper
    x: np.ndarray
    prior_sigma: np.ndarray  # the free parameters' prior sigmas as scaled
    implausible: list[str]
    region: list[RegionScore] = field(default_factory=list)

    @property
    def mean_ratio(self) -> float:
        return float(np.mean([s.ratio for s in self.region])) if self.region else np.nan

    @property
    def max_ratio(self) -> float:
        return float(np.max([s.ratio for s in self.region])) if self.region else np.nan

    def to_json(self) -> dict[str, Any]:
        return {"factors": dict(sorted(self.hyper.factors.items())),
                "length_sigma_mm": self.hyper.length_sigma_mm,
                "discrepancy_amplitude_mm": self.hyper.amplitude_mm,
                "discrepancy_length_scale_deg": self.hyper.length_scale_deg,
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

    def to_json(self) -> dict[str, Any]:
        return {"method": "leave-region-out cross-validation (the tails of joints 1-3 "
                          "held out) among the candidate prior scales; implausible "
                          f"parameters (beyond {PLAUSIBLE_SIGMAS:g} tolerances) excluded",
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
    z = np.abs(x - problem.prior_mean) / problem.unscaled_prior_sigma
    return [names[k] for k, g in enumerate(groups) if g is not None and z[k] > PLAUSIBLE_SIGMAS]


def _candidate(label: str, problem: Problem, x: np.ndarray, groups: list[str | None],
               names: list[str], joints_deg: np.ndarray, start: dict[str, float],
               tau: float | None, sigma_mm: float, nuisance: np.ndarray,
               nominal: dict[str, np.ndarray]) -> Candidate:
    fixed, allow = label.startswith(FIXED), not label.endswith(WITHOUT)
    hyper = gp.choose_hyper(problem, x, groups, joints_deg, start, tau, sigma_mm,
                            fixed_factors=fixed, allow_discrepancy=allow)
    for _ in range(2):  # the linearisation moves with the estimate: once more from there
        sigma = _prior_sigma(problem, groups, hyper.factors)
        x = gp.refit(problem, x, hyper, joints_deg, sigma)
        hyper = gp.choose_hyper(problem, x, groups, joints_deg, hyper.factors, tau,
                                hyper.length_sigma_mm, fixed_factors=fixed,
                                allow_discrepancy=allow)
    sigma = _prior_sigma(problem, groups, hyper.factors)
    x = gp.refit(problem, x, hyper, joints_deg, sigma)
    candidate = Candidate(label, hyper, x, sigma, _implausible(problem, x, groups, names))
    for name, test in gp.region_folds(joints_deg):
        held = gp.held_out(problem, x, hyper, joints_deg, sigma, [test])[test]
        if name not in nominal:
            nominal[name] = gp.nominal_held_out(problem, joints_deg, nuisance, test)
        candidate.region.append(RegionScore(name, int(test.size),
                                            float(np.sqrt(np.mean(held**2))),
                                            float(np.sqrt(np.mean(nominal[name] ** 2)))))
    return candidate


def _pick(candidates: list[Candidate]) -> tuple[Candidate, str]:
    plausible = [c for c in candidates if not c.implausible]
    if not plausible:
        best = min(candidates, key=lambda c: (len(c.implausible), c.mean_ratio))
        return best, (f"no candidate is plausible; {best.label} has the fewest parameters "
                      f"beyond {PLAUSIBLE_SIGMAS:g} tolerances ({', '.join(best.implausible)})")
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
                 seed: int = 0) -> FinalChoice:
    """The candidates (module docstring) from the MAP estimate x of `problem` (free
    parameter `names`, their scale `groups`, the positions `nuisance` of the anchor and
    cable zero), the chosen one, its discrepancy, posterior sigma and 10-fold CV."""
    joints = np.asarray(joints_deg, float)
    labels = [label for label in LABELS if scale_by_evidence or label.startswith(FIXED)]
    nominal: dict[str, np.ndarray] = {}
    sigma_mm = float(problem.length_sigma_mm)
    candidates = [_candidate(label, problem, x, groups, names, joints, start, tau, sigma_mm,
                             nuisance, nominal) for label in labels]
    chosen, reason = _pick(candidates)
    found = gp.conditioned(problem, chosen.x, chosen.hyper, joints)
    cv = None
    if cv_folds:
        order = np.random.default_rng(seed).permutation(problem.n_poses)
        cv = gp.held_out(problem, chosen.x, chosen.hyper, joints, chosen.prior_sigma,
                         list(np.array_split(order, cv_folds)))
    return FinalChoice(chosen, candidates, reason, found,
                       gp.posterior_sigma(problem, chosen.x, chosen.hyper, joints,
                                          chosen.prior_sigma), cv)
