"""The certificate's robustness section: outliers, blocks of them, and the cable-zero drift.

From the calibration (`station.identify.robust`, `station.identify.drift` entries of its
JSON) and the session it was made from: the loss the fit used, the share of poses it
rejected and the warnings, every block of consecutive outliers with its rows, plan poses,
times and residuals (a block usually means the set-up changed), and the drift of the
cable zero found from the reference-pose visits (or why it could not be estimated).
The outliers themselves, one by one, are in `provenance.outliers`.
"""

from __future__ import annotations

import datetime as dt
from typing import Any

import numpy as np

from station.certificate.figures import format_figure, round_figure
from station.model.calibration import Calibration
from station.session.reader import Session


def _utc(t_s: float) -> str | None:
    if not np.isfinite(t_s):
        return None
    return dt.datetime.fromtimestamp(float(t_s), dt.UTC).isoformat(timespec="seconds").replace(
        "+00:00", "Z")


def _blocks(session: Session, cal: Calibration) -> list[dict[str, Any]]:
    p = session.poses
    out = []
    for first, last in cal.report.outlier_blocks or []:
        residuals = np.asarray(cal.residuals_after_mm[first : last + 1], float)
        out.append({
            "first_row": int(first),
            "last_row": int(last),
            "n_poses": int(last - first + 1),
            "first_plan_index": int(p.plan_index[first]),
            "last_plan_index": int(p.plan_index[last]),
            "start_utc": _utc(p.t_start_s[first]),
            "end_utc": _utc(p.t_end_s[last]),
            "mean_residual_mm": round_figure(float(residuals.mean()), "length_mm"),
            "max_abs_residual_mm": round_figure(float(np.abs(residuals).max()), "length_mm"),
        })
    return out


def _drift(cal: Calibration) -> dict[str, Any]:
    doc = cal.report.drift or {"status": "no_reference",
                                     "message": "not recorded by this calibration"}
    out: dict[str, Any] = {"status": str(doc["status"]), "message": str(doc["message"]),
                           "n_visits": int(doc.get("n_visits", 0))}
    for key in ("range_mm", "end_mm", "noise_mm"):
        if doc.get(key) is not None:
            out[key] = round_figure(float(doc[key]), "length_mm")
    if doc.get("p_value") is not None:
        out["p_value"] = float(f"{doc['p_value']:.3g}")
    return out


def section(session: Session, cal: Calibration) -> dict[str, Any]:
    """The `robustness` entry of certificate.json (module docstring)."""
    report = cal.report
    return {
        "loss": str((report.robust or {}).get("loss", "")),
        "outlier_share": round(float(report.outlier_share or 0.0), 4),
        "warnings": [w.text for w in report.warnings or []],
        "blocks": _blocks(session, cal),
        "drift": _drift(cal),
    }


def listings(cert: dict[str, Any]) -> list[tuple[str, list[str]]]:
    """(title, lines) for the PDF's outlier section: blocks, drift, warnings."""
    r = cert.get("robustness")
    if not r:
        return []
    length = lambda v: format_figure(v, "length_mm")  # noqa: E731
    blocks = [
        f"session rows {b['first_row']}-{b['last_row']} ({b['n_poses']} poses, plan poses "
        f"{b['first_plan_index']}-{b['last_plan_index']}"
        + (f", {b['start_utc']} .. {b['end_utc']}" if b["start_utc"] else "")
        + f"): mean residual {length(b['mean_residual_mm'])} mm, largest "
        f"{length(b['max_abs_residual_mm'])} mm"
        for b in r["blocks"]
    ]
    d = r["drift"]
    drift = [d["message"]]
    if d["status"] == "found":
        drift.append(f"drift over the collection {length(d['range_mm'])} mm, removed from every "
                     f"pose; noise of the visits {length(d['noise_mm'])} mm")
    share = f"{100 * r['outlier_share']:.1f} % of the poses rejected by the fit ({r['loss']} loss)"
    return [
        ("Blocks of consecutive outliers (the set-up probably changed there)", blocks),
        ("Cable-zero drift during the collection (reference-pose visits)", drift),
        ("Robust fit", [share, *r["warnings"]]),
    ]
