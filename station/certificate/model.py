"""The certificate's content as one JSON-ready dict, built from a session and a calibration.

Everything a customer keeps is in this dict; the PDF is a rendering of it and
`station verify` rebuilds it from the session and compares. Layout (docs/certificate.md,
and the schema in `schema/certificate.schema.json`):

  certificate_id (from the content: `certificate_id`), certificate_id_rule, date,
              issued_utc, station_version, software{...}
  identity    robot{model, serial, controller, robotware}, sensor{model, serial},
              indicator{model, serial, register_map}, operator
  provenance  session file, SHA-256, size, created/completed, pose counts, time span,
              pose flags, outliers, skipped poses (events) and plan poses never stored
  method      estimator, model, settings (cv folds, seed, robot, hook, outlier rule),
              identified parameters, those held at nominal with the reason, condition number
  results     metrics {before, after, cv}, parameters with sigma and a significance flag,
              cable anchor, per-pose residuals
  acceptance  quantity (cross-validated RMSE), threshold, value, verdict PASS / FAIL /
              INCOMPLETE and the rules it rests on, each held or not (`verdict`)
  uncertainty the expanded uncertainty (k = 2) of the stated figures and its budget
  envelope    the joint ranges the calibration is valid in (station.model.envelope)
  calibration the calibration's robot serial, controller, digest and digest_version
              (station.model.digest)
  validation  (when a validation session is attached) its figures, as given
  formats     the resolution of each kind of figure (see `figures`)

Every figure is rounded as `figures` says, so equal dicts mean equal certificates.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import json
import math
import platform
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np

from station import __version__
from station.certificate import robustness, uncertainty, verdict
from station.certificate.figures import FORMATS, UNIT_FORMAT, round_figure, round_list
from station.errors import StationError
from station.identify import robust
from station.identify.calibrate import Settings, prior_settings_from_json
from station.identify.settings import settings_json as identification_settings_json
from station.model.calibration import Calibration
from station.model.digest import DIGEST_VERSION, sha256_file
from station.model.envelope import MARGIN_FRACTION, Envelope
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK
from station.robots import load_robot
from station.session import PoseFlag, Session, schema
from station.session.audit import skipped_poses

FORMAT = "station-certificate"
VERSION = 1

# A parameter is "significant" when its deviation is at least SIGNIFICANCE_K standard
# uncertainties (coverage factor k = 2, about 95 %): |deviation| >= 2 sigma. Otherwise the
# deviation cannot be told from zero with these poses and the certificate flags it.
SIGNIFICANCE_K = 2.0

# A deviation beyond verdict.PRIOR_SIGMAS prior sigmas (its tolerance) is not a
# manufacturing error of a robot arm: the fit has moved along a weakly determined direction.
# Flagged, never hidden, and the verdict fails on it. Where CAL.json gives no prior_sigma (an
# older file), the kinematic parameters use the prior the UKF starts from: 1 mm and 0.2 deg.
FALLBACK_PRIOR_MM = 1.0
FALLBACK_PRIOR_DEG = 0.2
N_KINEMATIC = 24

# Event kinds in the session log (station.collect.procedure.SessionSubscriber): a plan pose
# given up ("skipped", with the reason), and an attempt that failed its checks ("rejected";
# the pose may have been retaken and stored afterwards). Each event is listed with the
# kind its session stored (older sessions: "reject"), so a certificate still verifies.
REJECT_EVENT_KINDS = (schema.REJECTED,)

ESTIMATORS = {
    "ukf-slm": "unscented Kalman filter estimate, refined by the variable-step "
    "Levenberg-Marquardt method (SLM)",
    "ukf": "unscented Kalman filter, parameters as the state, one pose per update",
    "slm": "variable-step Levenberg-Marquardt (step scaled by delta_t, delta_t+1 = mu delta_t)",
    "lm": "Levenberg-Marquardt least squares",
    "ekf": "extended Kalman filter",
    "bas": "beetle antennae search",
    "pso": "particle swarm optimisation",
    "de": "differential evolution",
    "rbf": "least squares plus a radial-basis-function compensation of the residual",
}

MODELS = {
    "cartesian": "P_i = x_ctrl,i + FK(q_i; theta) - FK(q_i; theta_nom), L_i = |P_i - P0| + l0 "
    "(controller-reported flange position as the zeroth-order position)",
    "joints": "P_i = FK(q_i; theta), L_i = |P_i - P0| + l0 (joint angles only)",
}

ACCEPTANCE_RULE = (
    "PASS if every rule holds; FAIL if a measured rule (parameters, cross-validated RMSE, "
    "validation) fails; otherwise INCOMPLETE (identity missing or no validation attached)"
)

PACKAGES = ("numpy", "scipy", "filterpy", "h5py", "matplotlib")


@dataclass(frozen=True)
class SessionFile:
    """The session file as the certificate identifies it: name, SHA-256 and size."""

    name: str
    sha256: str
    size_bytes: int

    @classmethod
    def of(cls, path: str | Path) -> SessionFile:
        path = Path(path)
        sha = sha256_file(path)
        return cls(path.name, sha, int(path.stat().st_size))


def settings_json(settings: Settings) -> dict[str, Any]:
    """The identification settings as recorded (enough to rerun `calibrate` exactly)."""
    return identification_settings_json(settings)


def settings_from_json(doc: dict[str, Any]) -> Settings:
    return Settings(
        method=str(doc["method"]),
        model=doc["model"],
        cv_folds=int(doc["cv_folds"]),
        seed=int(doc["seed"]),
        robot=str(doc["robot"]),
        hook_mm=tuple(float(v) for v in doc["hook_mm"]),  # type: ignore[arg-type]
        exclude_outliers=bool(doc["exclude_outliers"]),
        **prior_settings_from_json(doc),
    )


# The rule a certificate's id was made by (`certificate_id_rule`): "content" since issue 24;
# a certificate without the key was issued with `legacy_certificate_id`.
ID_RULE = "content"
# Not part of what a certificate says, so not part of its id: when in the day it was issued
# and with which software (the date is in the id; the content digest covers the rest).
OUTSIDE_ID = ("certificate_id", "issued_utc", "software", "station_version", "pdf_sha256",
              "digest_sha256")


def certificate_id(cert: dict[str, Any], date: str) -> str:
    """`SC-YYYYMMDD-XXXXXXXXXX`: the issue date and 10 hex digits of SHA-256 over the
    certificate's content (everything but `OUTSIDE_ID`, and the calibration file's name and
    hash added on writing): the session, the calibration's digest, the settings, the
    identity, the validation, the threshold and the verdict. Two certificates that say
    anything different have different ids; the same certificate issued again the same day
    has the same one (and is refused in a folder that holds it, unless --force archives it)."""
    body = {k: v for k, v in cert.items() if k not in OUTSIDE_ID}
    calibration = body.get("calibration")
    if isinstance(calibration, dict):
        body["calibration"] = {k: v for k, v in calibration.items()
                               if k not in ("file", "file_sha256")}
    key = json.dumps({"content": body, "date": date}, sort_keys=True,
                     separators=(",", ":"), ensure_ascii=True)
    return f"SC-{date.replace('-', '')}-{hashlib.sha256(key.encode()).hexdigest()[:10].upper()}"


def legacy_certificate_id(
    session_sha256: str, settings: Settings, date: str, threshold_mm: float
) -> str:
    """The id of a certificate issued before issue 24 (no `certificate_id_rule`): the date
    and SHA-256 over the session hash, the settings, the threshold and the date only (so an
    INCOMPLETE and a later PASS certificate of one session shared it). `station verify`
    checks such a certificate by this rule."""
    key = json.dumps(
        {
            "session_sha256": session_sha256,
            "settings": settings_json(settings),
            "threshold_mm": round_figure(threshold_mm, "length_mm"),
            "date": date,
        },
        sort_keys=True,
    )
    return f"SC-{date.replace('-', '')}-{hashlib.sha256(key.encode()).hexdigest()[:10].upper()}"


def stamp_identity(cal: Calibration, session: Session, session_sha256: str) -> None:
    """Give a calibration the identity its certificate states: the session's robot serial
    and controller and the session file's SHA-256 (what `station identify` stamps on it from
    the same session, so both name it by the same digest)."""
    robot = session.identity.get("robot") or {}
    cal.robot_serial = str(robot.get("serial") or "")
    cal.controller = str(robot.get("controller") or "")
    cal.source_sha256 = session_sha256


def content_digest(doc: dict[str, Any]) -> str:
    """SHA-256 of the canonical JSON of the certificate without its `digest_sha256`: any
    edit of the file after issue changes it (an integrity check, not a signature)."""
    body = {k: v for k, v in doc.items() if k != "digest_sha256"}
    text = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()


def iso_utc(t_s: float) -> str:
    return (
        dt.datetime.fromtimestamp(t_s, dt.UTC)
        .isoformat(timespec="seconds")
        .replace("+00:00", "Z")
    )


def software_versions() -> dict[str, str]:
    versions = {"station": __version__, "python": platform.python_version()}
    for name in PACKAGES:
        try:
            versions[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            versions[name] = "unknown"
    return versions


def _identity(session: Session) -> dict[str, Any]:
    ident = session.identity
    text = lambda group, key: str((ident.get(group) or {}).get(key, "") or "")  # noqa: E731
    register_map = (ident.get("indicator") or {}).get("register_map") or {}
    return {
        "robot": {k: text("robot", k) for k in ("model", "serial", "controller", "robotware")},
        "sensor": {k: text("sensor", k) for k in ("model", "serial", "accuracy_mm",
                                                  "resolution_mm", "calibration_ref",
                                                  "calibration_due")},
        "environment": {"ambient_temperature_c": text("environment", "ambient_temperature_c")},
        "indicator": {
            "model": text("indicator", "model"),
            "serial": text("indicator", "serial"),
            "register_map": register_map if isinstance(register_map, dict) else {},
        },
        "operator": str(ident.get("operator", "") or ""),
    }


def _time_span(session: Session) -> dict[str, Any]:
    p = session.poses
    times = np.concatenate([p.t_start_s, p.t_end_s]) if len(p) else np.empty(0)
    times = times[np.isfinite(times)]
    if not times.size:
        return {"start_utc": None, "end_utc": None, "duration_s": None}
    return {
        "start_utc": iso_utc(float(times.min())),
        "end_utc": iso_utc(float(times.max())),
        "duration_s": round_figure(float(times.max() - times.min()), "duration_s"),
    }


def _source(session: Session) -> dict[str, Any] | None:
    source = session.config.get("source") if isinstance(session.config, dict) else None
    if not isinstance(source, dict):
        return None
    return {k: str(source.get(k, "")) for k in ("kind", "file", "sha256")}


def _provenance(session: Session, file: SessionFile, cal: Calibration) -> dict[str, Any]:
    p = session.poses
    flags = {
        flag.name: int(np.count_nonzero(p.flags & flag.value))
        for flag in PoseFlag
        if flag.value and flag.name
    }
    outliers = [
        {
            "row": int(row),
            "plan_index": int(p.plan_index[row]),
            "residual_mm": round_figure(float(cal.residuals_after_mm[row]), "length_mm"),
        }
        for row in cal.outliers
    ]
    def events(kinds: tuple[str, ...]) -> list[dict[str, str]]:
        return [
            {"time_utc": iso_utc(e.time_s), "kind": e.kind, "reason": e.message}
            for e in session.events
            if schema.event_kind(e.kind) in kinds
        ]

    def skips(collected_later: bool) -> list[dict[str, str]]:
        return [
            {"time_utc": iso_utc(s.event.time_s), "kind": s.event.kind, "reason": s.event.message}
            for s in skipped_poses(session)
            if s.collected_later == collected_later
        ]

    counts: dict[str, int] = {}
    for e in session.events:
        counts[e.kind] = counts.get(e.kind, 0) + 1
    return {
        "session_file": file.name,
        "session_sha256": file.sha256,
        "session_size_bytes": file.size_bytes,
        "session_format_version": int(session.version),
        "session_created_utc": session.created,
        "session_completed_utc": str(session.attributes.get("completed", "") or "") or None,
        "session_complete": bool(session.complete),
        "session_station_version": session.station_version,
        "source": _source(session),
        "n_poses": int(session.n_poses),
        "n_planned": int(session.plan_joints_deg.shape[0]),
        "missing_plan_indices": [int(i) for i in session.missing_plan_indices],
        "time_span": _time_span(session),
        "flags": {name: n for name, n in flags.items() if n},
        "outliers": outliers,
        "skipped": skips(collected_later=False),  # given up: not in the data
        "skipped_then_collected": skips(collected_later=True),  # a resumed run collected them
        "rejected_attempts": events(REJECT_EVENT_KINDS),
        "event_counts": dict(sorted(counts.items())),
        "joint_coverage": _joint_coverage(session, cal.robot),
    }


def _joint_coverage(session: Session, robot_key: str) -> list[dict[str, Any]]:
    """Per joint: range of the poses, the joint limits, and the share of the limit range
    the poses span (an identification is only trustworthy inside the measured workspace)."""
    robot = load_robot(robot_key)
    q = session.poses.joints_deg
    out = []
    for j in range(q.shape[1]):
        lo, hi = float(q[:, j].min()), float(q[:, j].max())
        lim_lo, lim_hi = float(robot.joint_min_deg[j]), float(robot.joint_max_deg[j])
        share = 100.0 * (hi - lo) / (lim_hi - lim_lo) if lim_hi > lim_lo else 0.0
        out.append(
            {
                "joint": f"q{j + 1}",
                "min_deg": round_figure(lo, "joint_deg"),
                "max_deg": round_figure(hi, "joint_deg"),
                "limit_min_deg": round_figure(lim_lo, "joint_deg"),
                "limit_max_deg": round_figure(lim_hi, "joint_deg"),
                "coverage_percent": round_figure(share, "percent"),
            }
        )
    return out


def _prior_sigma(k: int, p: dict[str, Any]) -> float | None:
    """The parameter's prior sigma (display units): CAL.json's, else the fallback prior for
    the kinematic parameters, else None (no plausibility judgement)."""
    if p.get("prior_sigma") is not None:
        return float(p["prior_sigma"])
    if k < N_KINEMATIC:
        return FALLBACK_PRIOR_MM if p["unit"] == "mm" else FALLBACK_PRIOR_DEG
    return None


def _parameters(cal: Calibration) -> list[dict[str, Any]]:
    out = []
    for k, p in enumerate(cal.to_json()["parameters"]):
        kind = UNIT_FORMAT[p["unit"]]
        deviation = round_figure(p["deviation"], kind)
        sigma = round_figure(p["sigma"], kind) if p["identified"] else None
        significant = None
        if p["identified"]:
            # on the printed figures, so a reader can check the flag from the table
            significant = sigma is not None and abs(deviation) >= SIGNIFICANCE_K * sigma
        prior = round_figure(_prior_sigma(k, p), kind)
        plausible = None
        if prior and p["identified"]:
            plausible = abs(deviation) <= verdict.PRIOR_SIGMAS * prior
        out.append(
            {
                "name": p["name"],
                "unit": p["unit"],
                "nominal": round_figure(p["nominal"], kind),
                "deviation": deviation,
                "sigma": sigma,
                "identified": bool(p["identified"]),
                "significant": significant,
                "prior_sigma": prior,
                "plausible": plausible,
                "determined": p.get("determined"),  # "data" | "partly" | "prior" (issue 11)
                "reason": p["reason"] if not p["identified"] else "",
            }
        )
    return out


def _metrics(m: dict[str, float] | None) -> dict[str, float | None] | None:
    if m is None:
        return None
    return {k: round_figure(m[k], "length_mm") for k in ("rmse_mm", "mean_abs_mm", "max_mm")}


def _cv_per_pose(cal: Calibration) -> list[float | None]:
    """CV residuals are over the poses the fit used; put them back at their session rows."""
    n = cal.n_poses
    out: list[float | None] = [None] * n
    if cal.cv_residuals_mm is None:
        return out
    rows = np.setdiff1d(np.arange(n), cal.outliers)
    for row, value in zip(rows, cal.cv_residuals_mm, strict=True):
        out[int(row)] = round_figure(float(value), "length_mm")
    return out


def _results(cal: Calibration) -> dict[str, Any]:
    layout = cal.layout
    anchor_sigma = [
        round_figure(float(s), "length_mm") if np.isfinite(s) else None for s in cal.sigma[ANCHOR]
    ]
    n_used = cal.n_poses - len(cal.outliers)
    zero_sigma = cal.sigma[CABLE_ZERO]
    return {
        "n_poses_used": int(n_used),
        "metrics": {k: _metrics(cal.metrics.get(k)) for k in ("before", "after", "cv")},
        "parameters": _parameters(cal),
        "anchor_mm": {
            "position": round_list(cal.values[ANCHOR], "length_mm"),
            "sigma": anchor_sigma,
        },
        "hook_mm": round_list(cal.values[HOOK], "length_mm"),
        "cable_zero_mm": {
            "value": round_figure(float(cal.values[CABLE_ZERO]), "length_mm"),
            "sigma": round_figure(float(zero_sigma), "length_mm")
            if np.isfinite(zero_sigma)
            else None,
        },
        "residuals_mm": {
            "before": round_list(cal.residuals_before_mm, "length_mm"),
            "after": round_list(cal.residuals_after_mm, "length_mm"),
            "cv": _cv_per_pose(cal),
        },
        "robot_model": layout.robot.model,
    }


def _method(cal: Calibration, settings: Settings) -> dict[str, Any]:
    params = cal.to_json()["parameters"]
    return {
        "estimator": settings.method,
        "estimator_description": ESTIMATORS.get(settings.method, settings.method),
        "model": settings.model,
        "model_description": MODELS.get(settings.model, settings.model),
        "settings": settings_json(settings),
        "outlier_rule": robust.rule_text(settings.loss),
        "before_definition": "nominal kinematics, only the cable anchor and cable zero fitted",
        "cv_definition": f"{settings.cv_folds}-fold cross-validation (folds shuffled with seed "
        f"{settings.seed}): each pose predicted by the parameters fitted without its fold",
        "significance_rule": f"significant if |deviation| >= {SIGNIFICANCE_K:g} sigma "
        "(coverage factor k = 2); sigma is the standard uncertainty (k = 1) of the fit",
        "plausibility_rule": f"an identified deviation is implausible beyond "
        f"{verdict.PRIOR_SIGMAS:g} prior sigmas (its tolerance; {FALLBACK_PRIOR_MM:g} mm and "
        f"{FALLBACK_PRIOR_DEG:g} deg for kinematic parameters without one)",
        "n_parameters": len(params),
        "identified": [p["name"] for p in params if p["identified"]],
        "held_at_nominal": [
            {"name": p["name"], "reason": p["reason"]} for p in params if not p["identified"]
        ],
        "condition_number": round_figure(cal.condition_number, "ratio"),
        "status": cal.status,
        "message": cal.message,
    }


def _acceptance(
    cal: Calibration,
    threshold_mm: float,
    identity: dict[str, Any],
    provenance: dict[str, Any],
    parameters: list[dict[str, Any]],
    validation: dict[str, Any] | None,
) -> dict[str, Any]:
    cv = cal.metrics.get("cv")
    if cv is None:
        raise StationError("a certificate needs cross-validated figures: use --cv 2 or more")
    value = round_figure(cv["rmse_mm"], "length_mm")
    threshold = round_figure(threshold_mm, "length_mm")
    assert value is not None and threshold is not None
    judged = verdict.judge(identity, provenance["time_span"], parameters, value, threshold,
                           validation, cal.report.adequacy,
                           cal.report.outlier_blocks or [])
    return {
        "quantity": "cross-validated RMSE of the cable length",
        "rule": ACCEPTANCE_RULE,
        "threshold_mm": threshold,
        "value_mm": value,
        **judged,
    }


def _uncertainty(session: Session, cal: Calibration, identity: dict[str, Any],
                 validation: dict[str, Any] | None) -> dict[str, Any]:
    """The budget of the stated cross-validated RMSE (and of the validation figure)."""
    p = session.poses
    cv = cal.metrics["cv"] or {}
    n_cv = 0 if cal.cv_residuals_mm is None else int(cal.cv_residuals_mm.shape[0])
    out = {"cv_rmse": uncertainty.budget(identity, p.length_spread_mm, p.n_samples,
                                          float(cv.get("rmse_mm", math.nan)), n_cv)}
    figure = verdict.validation_figure_mm(validation)
    if figure is not None:
        n_val = int((validation or {}).get("n_poses") or 0)
        out["validation"] = uncertainty.budget(identity, p.length_spread_mm, p.n_samples,
                                               figure, n_val)
    return out


def _envelope(cal: Calibration, session: Session) -> dict[str, Any]:
    """The calibration's validity envelope: per-joint ranges (deg) and the inside radius."""
    env = cal.envelope
    if env is None:  # an older calibration: the envelope of the poses it was fitted on
        rows = np.setdiff1d(np.arange(session.n_poses), cal.outliers)
        env = Envelope.from_joints(session.poses.joints_deg[rows])
    joints = [
        {
            "joint": f"q{j + 1}",
            "min_deg": round_figure(float(env.min_deg[j]), "joint_deg"),
            "max_deg": round_figure(float(env.max_deg[j]), "joint_deg"),
            "margin_deg": round_figure(float(MARGIN_FRACTION * env.scale_deg[j]), "joint_deg"),
        }
        for j in range(env.min_deg.shape[0])
    ]
    ranges = ", ".join(f"{c['joint']} {c['min_deg']:.2f} .. {c['max_deg']:.2f} deg"
                       for c in joints)
    return {
        "n_poses": env.n_poses,
        "joints": joints,
        "radius": round_figure(float(env.radius), "ratio"),
        "text": f"valid for poses with {ranges} (each widened by 5 % of its span), and no "
        f"further from a measured pose than the poses' own widest gap (scaled joint-space "
        f"distance {format(float(env.radius), '.3g')})",
    }


def build_certificate(
    session: Session,
    file: SessionFile,
    cal: Calibration,
    settings: Settings,
    accept_rmse_mm: float,
    issued: dt.datetime,
    validation: dict[str, Any] | None = None,
    operator_added: str = "",
) -> dict[str, Any]:
    """The certificate dict (without `pdf_sha256` and `digest_sha256`, added on writing).
    validation: the validation section (figures of a validation session), put in as given;
    None: no validation attached (the verdict is then at best INCOMPLETE).
    operator_added: the operator of a session that records none, given at certification
    (`certify --operator`): identity says so (`operator_added_at_certification`)."""
    if not (math.isfinite(accept_rmse_mm) and accept_rmse_mm > 0):
        raise StationError(f"--accept-rmse must be a positive number of mm, got {accept_rmse_mm}")
    if cal.n_poses != session.n_poses:
        raise StationError(
            f"the calibration has {cal.n_poses} poses but the session {session.n_poses}"
        )
    issued = issued.astimezone(dt.UTC).replace(microsecond=0)
    date = issued.date().isoformat()
    identity = _identity(session)
    if operator_added.strip() and not identity["operator"]:
        identity["operator"] = operator_added.strip()
        identity["operator_added_at_certification"] = True
    provenance = _provenance(session, file, cal)
    results = _results(cal)
    cert = {
        "format": FORMAT,
        "version": VERSION,
        "certificate_id": "",  # from the content, below
        "certificate_id_rule": ID_RULE,
        "date": date,
        "issued_utc": issued.isoformat().replace("+00:00", "Z"),
        "station_version": __version__,
        "software": software_versions(),
        "identity": identity,
        "provenance": provenance,
        "method": _method(cal, settings),
        "results": results,
        "acceptance": _acceptance(cal, accept_rmse_mm, identity, provenance,
                                  results["parameters"], validation),
        "uncertainty": _uncertainty(session, cal, identity, validation),
        "envelope": _envelope(cal, session),
        "robustness": robustness.section(session, cal),
        "calibration": {
            "robot_serial": identity["robot"]["serial"],
            "controller": identity["robot"]["controller"],
            "digest": cal.content_digest,
            "digest_version": DIGEST_VERSION,
        },
        "formats": dict(FORMATS),
    }
    if validation is not None:
        cert["validation"] = validation
    cert["certificate_id"] = certificate_id(cert, date)
    return cert


def parse_issued(text: str) -> dt.datetime:
    """The `issued_utc` of a certificate back as an aware datetime."""
    try:
        return dt.datetime.fromisoformat(text.replace("Z", "+00:00")).astimezone(dt.UTC)
    except ValueError:
        raise StationError(f"issued_utc {text!r} is not an ISO 8601 time") from None
