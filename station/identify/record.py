"""The Calibration of the final fit: which parameters it identified, their sigmas, the
prior as given and as the data scaled it, the report beside them (CAL.json's settings,
prior, screening, drift, adequacy and terms: `station.model.calibration_report`), and the
file the poses came from.
"""

from __future__ import annotations

import datetime as dt
import platform
from dataclasses import replace

import numpy as np

from station.identify import adequacy as adequacy_test
from station.identify import prior_scale as scale_fit
from station.identify import robust
from station.identify.base_set import NUISANCE, base_set
from station.identify.candidates import EVIDENCE, FinalChoice
from station.identify.choose import ChosenModel
from station.identify.drift import DriftFit
from station.identify.fit import Fit, evidence_of, prior_sigma, scale_groups
from station.identify.prior import determined, gauge_fixed
from station.identify.settings import Settings, settings_json
from station.model.calibration import Calibration
from station.model.calibration_report import CalibrationReport, Finding, FindingKind
from station.model.data import PoseData
from station.model.envelope import Envelope
from station.model.held import Held, HoldCause
from station.model.parameters import N_PARAMETERS, ParameterLayout
from station.model.terms.model import cable_model
from station.model.terms.termset import TermSet


def record_calibration(
    settings: Settings, layout: ParameterLayout, fit: Fit, chosen: ChosenModel,
    held: dict[int, Held], metrics: dict, residuals: tuple, outliers: np.ndarray,
    condition: float, elapsed: float, used: PoseData, drift: DriftFit, measured: PoseData,
    final: FinalChoice | None = None,
) -> Calibration:
    """The Calibration of the final fit on the kept poses `used`: which parameters it
    identified, their sigmas, the prior as given and as the data scaled it, its report
    (the screening of `chosen`, the drift, the adequacy, the terms); the file `measured`
    came from and the provenance beside it."""
    problem, result, model = fit.problem, fit.result, fit.model
    n_values = model.n_values
    identified, held = _identified(problem.free, settings, held, n_values)
    sigma = np.full(n_values, np.nan)
    sigma[problem.free] = result.sigma[: problem.free.size]  # [kinematics; drift shape]
    tolerance = prior_sigma(layout, settings.geometry_sigma, fit.terms)
    chosen_sigma = tolerance.copy()  # the prior as the data scaled it
    if settings.has_prior:
        chosen_sigma[problem.free] = problem.prior_sigma[: problem.free.size]
    before, after, cv = residuals
    return Calibration(
        method=settings.method.value, model=settings.model, robot=settings.robot,
        n_poses=measured.n_poses, values=fit.values, base_values=fit.base_values, sigma=sigma,
        identified=identified, held=held, metrics=metrics, residuals_before_mm=before,
        residuals_after_mm=after, cv_residuals_mm=cv, outliers=[int(i) for i in outliers],
        condition_number=condition, elapsed_s=elapsed, history=result.history,
        status=result.status, message=result.message, correction=result.correction,
        envelope=Envelope.from_joints(used.joints_deg), prior_sigma=tolerance,
        chosen_prior_sigma=chosen_sigma if settings.has_prior else None,
        determined=[determined(chosen_sigma[k], sigma[k]) for k in range(n_values)],
        report=_report(settings, layout, fit, chosen, used, drift, measured.n_poses, final),
        terms=fit.terms, discrepancy=fit.discrepancy, source_sha256=measured.source_sha256,
        provenance=provenance(measured),
    )


def _report(settings: Settings, layout: ParameterLayout, fit: Fit, chosen: ChosenModel,
            used: PoseData, drift: DriftFit, n_poses: int,
            final: FinalChoice | None = None) -> CalibrationReport:
    """CAL.json's entries beside the parameters: the settings, the prior, the screening of
    the `n_poses` poses, the drift, the adequacy (a warning when the model does not
    explain the data) and the term families."""
    report = robust.screening(chosen.flagged, n_poses, settings.loss, chosen.screening,
                              excluded=settings.exclude_outliers)
    adequacy = _adequacy(fit, used, settings, layout, drift)
    report.settings = settings_json(settings)
    report.prior = _prior_json(settings, layout, fit)
    report.drift, report.adequacy = drift.to_json(), adequacy
    report.terms = _terms_json(fit, chosen.terms, chosen.selection)
    pushed = _pushed(final)
    if pushed is not None:
        adequacy = {**adequacy, "adequate": False, "pushed": pushed.text}
        report.adequacy = adequacy
    if not adequacy["adequate"] and adequacy["chi2_per_dof"] is not None:
        report.warnings = [*(report.warnings or []),
                           Finding(FindingKind.INADEQUATE, adequacy["message"])]
    if pushed is not None:
        report.warnings = [*(report.warnings or []), pushed]
    if final is not None:
        report.final = final.to_json()
        report.prior = {**report.prior, "scale": {
            "method": "the final stage: the candidate prior scales compared by leave-region-out "
                      "cross-validation (station.identify.candidates; CAL.json final)",
            "chosen": final.chosen.label,
            "factors": dict(sorted(final.chosen.hyper.factors.items())),
            "bounds": list(scale_fit.SCALE_BOUNDS),
            "hyperprior_factor_1sigma": float(np.exp(final.hyper_log_sigma or 0.0)),
            "evidence": report.prior.get("scale")}}
    return report


def _pushed(final: FinalChoice | None) -> Finding | None:
    """The finding that the data push a group's scale beyond its hyperprior (the evidence
    candidate's factors), or None."""
    if final is None:
        return None
    evidence = next((c for c in final.candidates if c.label == EVIDENCE), None)
    if evidence is None:
        return None
    pushed = scale_fit.pushed_factors(evidence.hyper.factors, final.hyper_log_sigma)
    return Finding.pushed(pushed) if pushed else None


def _prior_json(settings: Settings, layout: ParameterLayout, fit: Fit) -> dict[str, object]:
    """CAL.json's "prior": its kind, the cable-length sigma used and where it came from,
    the gauge-fixed parameters, where the robot's tolerances came from, and its scale."""
    return {
        "kind": settings.prior.value,
        "length_sigma_mm": fit.problem.length_sigma_mm,
        "length_sigma_source": _SIGMA_SOURCES.get(fit.length_sigma_source, ""),
        "gauge_fixed": [layout.names[k] for k in gauge_fixed(layout)]
        if settings.has_prior
        else [],
        "tolerance_sources": dict(layout.robot.tolerances.source)
        if layout.robot.tolerances
        else {},
        "scale": _scale_json(fit, settings),
    }


def _scale_json(fit: Fit, settings: Settings) -> dict:
    """CAL.json `prior.scale`: the factors, how they were chosen, and the evidence's curve."""
    if not settings.has_prior:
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
    values = fit.values
    r = fit.residuals_mm(fit.model, used)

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


def _identified(free: np.ndarray, settings: Settings, held: dict[int, Held], n_values: int
                ) -> tuple[np.ndarray, dict[int, Held]]:
    """Which parameters the data identified, and why each other one is held. A
    non-parametric correction (rbf) leaves the kinematics at the "before" fit: only the
    nuisance parameters are identified, the others are held by the correction."""
    corrects = settings.method.is_correction
    identified = np.zeros(n_values, bool)
    identified[np.intersect1d(free, NUISANCE) if corrects else free] = True
    if corrects:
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


def term_identifiability(fit: Fit) -> dict[str, str]:
    """For each term parameter of a fit: "" when the poses identify it beside the
    geometric base set (`identifiability.base_parameters` with that set forced, on the
    joints model's Jacobian at the estimate), else why not."""
    terms = fit.terms
    if terms is None or not terms.families:
        return {}
    layout = fit.model.layout
    data = fit.model.data  # type: ignore[attr-defined]
    _, dropped, _ = base_set(layout, data, fit.values, terms=terms)
    names = [*layout.names, *terms.names]
    return {names[k]: str(dropped[k]) if k in dropped else ""
            for k in range(N_PARAMETERS, fit.model.n_values)}
