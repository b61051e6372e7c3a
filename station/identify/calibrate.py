"""The identification's front door: validate, fit "before", choose the free parameters,
dispatch to an estimator, screen outliers, cross-validate, record. Every method goes
through here.

Steps (figures in mm), each in its own module:
0. Drift: with reference-pose visits in the data, the cable zero's drift over the
   collection is fitted from them and removed from every pose (`station.identify.drift`);
   after step 4 its shape is fitted jointly with the kinematics on every kept pose
   (`station.identify.joint_drift`), and the corrected poses are those of that fit.
1-3. "Before" (nominal kinematics with the anchor and cable zero fitted), the free
   parameters (all but the gauge with the tolerance prior, the base set without), the
   chosen estimator, sigma_L and the prior's scale (`station.identify.fit`).
4. Outliers and the model (`station.identify.choose`): the robust fit flags the poses
   its final weights reject; the calibration is then steps 1-3 on the poses it keeps, a
   reweighting with weights 0 and 1 (Rousseeuw & Leroy, "Robust Regression and Outlier
   Detection", 1987, ch. 1.2). `terms` auto keeps the term families the data support
   (forward selection by the evidence), then repeats step 4 with them.
5. k-fold cross-validation (`station.identify.crossval`), seeded; with the prior and a
   method whose answer is its last stage's minimum, each fold starts from the full fit.
Finally the residual is compared with the measurement's noise (`station.identify.adequacy`)
and the Calibration is recorded (`station.identify.record`).
"""

from __future__ import annotations

import time
from dataclasses import replace

import numpy as np

from station.errors import StationError
from station.identify import drift as drift_fit
from station.identify.base_set import NUISANCE
from station.identify.candidates import final_stage
from station.identify.choose import choose_model
from station.identify.crossval import FIT_SHARE, Progress, cross_validate
from station.identify.drift import remove_drift
from station.identify.fit import Fit, TooFewPoses, fit_before, fit_poses, prior_sigma
from station.identify.joint_drift import joint_drift_fit
from station.identify.methods import get_estimator
from station.identify.metrics import length_metrics
from station.identify.problem import Problem
from station.identify.record import record_calibration
from station.identify.settings import (
    Settings,
    TermChoice,
    prior_settings_from_json,
    settings_json,
)
from station.inputs.poses import check_pose_count
from station.model.calibration import Calibration
from station.model.data import PoseData, validate
from station.model.parameters import ParameterLayout
from station.model.terms import families as term_families
from station.model.terms.termset import TermSet
from station.robots import load_robot


def check_settings(data: PoseData, settings: Settings) -> None:
    """StationError, before any fitting, for data or settings `calibrate` cannot use (the
    choices themselves are checked where they enter: `Settings`)."""
    validate(data, settings.robot)
    check_pose_count(data.n_poses, data.source or "data")
    get_estimator(settings.method)  # fail fast on a method this build lacks
    if settings.length_sigma_mm is not None and not settings.length_sigma_mm > 0:
        raise StationError("--length-sigma must be > 0 mm")
    if settings.sensor_sigma_mm is not None and not settings.sensor_sigma_mm > 0:
        raise StationError("--sensor-sigma must be > 0 mm")
    if settings.cv_folds and not 2 <= settings.cv_folds <= data.n_poses:
        raise StationError(
            f"--cv {settings.cv_folds}: {data.n_poses} poses allow 2 to {data.n_poses} "
            f"cross-validation folds"
        )


DEFAULT_SETTINGS = Settings()


def calibrate(data: PoseData, settings: Settings = DEFAULT_SETTINGS, *,
              progress: Progress | None = None) -> Calibration:
    """Identify the robot's parameters from measured poses (see the module docstring);
    `progress(text, fraction)` hears each stage as it starts."""
    tell = progress or (lambda text, fraction: None)
    check_settings(data, settings)
    layout = ParameterLayout.for_robot(load_robot(settings.robot))
    start = time.perf_counter()
    if data.approach is None:  # the approach of each pose, from the whole collection's order
        data = replace(data, approach=term_families.approach_signs(data.joints_deg,
                                                                   settings.approach.value))
    measured = data
    data, drift = remove_drift(data)
    chosen = choose_model(data, settings, layout, tell)
    model_settings = chosen.settings  # the prior's scale fixed when the evidence pushed it
    fit, flagged, terms = chosen.fit, chosen.flagged, chosen.terms
    model, held, condition = fit.model, fit.held, fit.condition_number
    # --keep-outliers: reported (outlier_share, blocks, warnings), not excluded
    outliers = flagged if settings.exclude_outliers else np.array([], int)
    used = data
    if outliers.size:
        used = data.subset(np.setdiff1d(np.arange(data.n_poses), outliers))
        fit = fit_poses(used, model_settings, layout, fit.problem.free, terms=terms, start=fit)
        if settings.has_prior:
            condition = fit.condition_number  # of the MAP problem actually solved
    kept = np.setdiff1d(np.arange(data.n_poses), outliers)
    if drift.found and not settings.method.is_correction:
        fit, drift = joint_drift_fit(fit, measured.subset(kept), drift, model_settings)
        data = drift_fit.corrected(measured, drift)
        used = data.subset(kept)
    tell("the final fit: the model discrepancy and the prior's scale by region-out "
         "cross-validation", FIT_SHARE * 0.8)
    fit, final = final_stage(fit, used, settings)
    elapsed = time.perf_counter() - start
    residuals_before = model.predict(fit.base_values) - data.length_mm  # the anchor fit in use
    # the calibration's own predictions, as evaluate gives them: with the discrepancy
    residuals_after = fit.residuals_mm(model, data)
    if fit.discrepancy is not None:
        residuals_after = residuals_after + fit.discrepancy.predict_mm(data.joints_deg)
    cv_residuals = None if final is None else final.cv_residuals_mm
    if settings.cv_folds and cv_residuals is None:
        cv_residuals = cross_validate(used, settings, layout, fit.problem.free, fit, progress)
    inliers = np.setdiff1d(np.arange(data.n_poses), outliers)
    metrics = {
        "before": length_metrics(residuals_before[inliers]),
        "after": length_metrics(residuals_after[inliers]),
        "cv": None if cv_residuals is None else length_metrics(cv_residuals),
    }
    return record_calibration(
        settings, layout, fit, chosen, held, metrics,
        (residuals_before, residuals_after, cv_residuals), outliers, condition, elapsed,
        used, drift, measured, final)


def identification_problem(data: PoseData, settings: Settings,
                           terms: TermSet | None = None) -> Problem:
    """The problem `calibrate` hands its estimator for `data` (steps 1-2; with the prior,
    at the cable-length sigma the fit converged to), e.g. for benchmarks; with the term
    families of `terms` (a calibration's `terms`), else the geometric model."""
    layout = ParameterLayout.for_robot(load_robot(settings.robot))
    return fit_poses(data, settings, layout, None, terms=terms).problem


__all__ = ["FIT_SHARE", "NUISANCE", "Fit", "Progress", "Settings", "TermChoice", "TooFewPoses",
           "calibrate", "check_settings", "fit_before", "identification_problem",
           "prior_settings_from_json", "prior_sigma", "settings_json"]
