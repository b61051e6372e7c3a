"""The certificate's validation section: what compensation gained on fresh poses.

`validation_section(V.h5, calibration)` recomputes the figures of a validation session
(`station validate`, `station.validate.evaluation.evaluate_session`: from the session alone) and
returns the section certificate.json holds under `validation`:

    {session_file, session_sha256, n_poses, calibration_digest,
     uncompensated {rmse_mm, mean_abs_mm, max_mm, n_measured, repeatability_mm},
     compensated   {...},
     errors_mm {uncompensated: [per pose], compensated: [per pose]}}

(measured minus expected cable length, mm). The session must have applied this
certificate's calibration: the digest it records must be the calibration's
(`station.model.digest.require_same_calibration`: StationError naming both otherwise).
`station verify --validation V.h5` rebuilds the section and compares it; `render(doc,
cert)` draws the before/after table, the per-pose plot of both errors and the session's
hash into the PDF.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from station.certificate.figures import L

FIGURES = ("rmse_mm", "mean_abs_mm", "max_mm", "n_measured", "repeatability_mm")
UNCOMPENSATED = "#d9822b"
COMPENSATED = "#1f5fa8"


def validation_section(path: str | Path, calibration: Any = None,
                       aliases: Sequence[str] = ()) -> dict[str, Any]:
    """The section for the validation session at `path` (module docstring); `aliases`:
    other digests the calibration went by (`Calibration.digests` before it was stamped with
    the session's identity)."""
    from station.model.digest import require_same_calibration, sha256_file
    from station.validate.evaluation import evaluate_session

    path = Path(path)
    plan, figures = evaluate_session(path)
    if calibration is not None:
        require_same_calibration(
            plan.calibration_digest, (*calibration.digests, *aliases),
            used_what=f"the validation session {path} applied calibration",
            certified_what="the calibration certified is",
            advice="validate the certified calibration (its calibration.json)")
    return {
        "session_file": path.name,
        "session_sha256": sha256_file(path),
        "n_poses": plan.n_poses,
        "calibration_digest": plan.calibration_digest,
        **{which: {k: figures[which][k] for k in FIGURES} for which in
           ("uncompensated", "compensated")},
        "errors_mm": {
            which: [p[f"error_{which}_mm"] for p in figures["poses"]]
            for which in ("uncompensated", "compensated")
        },
    }


def render(doc: Any, cert: dict[str, Any]) -> None:
    """The PDF section: before/after table, per-pose plot, the session's hash."""
    from station.certificate.layout import LEFT_MM, RIGHT_MM, Column

    section = cert.get("validation")
    if not section or "errors_mm" not in section:
        return
    doc.section("Validation on fresh poses (compensated targets)", keep_mm=100)
    doc.paragraph(
        f"{section['n_poses']} fresh poses inside the calibration's envelope, measured with "
        "the compensated joints and again with the uncompensated ones (station validate). "
        "Error: measured minus expected cable length at the intended point, mm; "
        "repeatability: 3 poses visited 5 times, mean + 3 s of the deviations (ISO 9283 RP "
        "along the cable).", size=7.2)

    def cell(value: Any) -> str:
        return "n/a" if value is None else L(value)

    rows = [[which, cell(f["rmse_mm"]), cell(f["mean_abs_mm"]), cell(f["max_mm"]),
             cell(f["repeatability_mm"]), str(f["n_measured"])]
            for which, f in (("uncompensated", section["uncompensated"]),
                             ("compensated", section["compensated"]))]
    doc.table([Column("targets", 40), Column("RMSE", 24, "right"),
               Column("mean |e|", 24, "right"), Column("max |e|", 24, "right"),
               Column("repeatability", 28, "right"), Column("poses", 16, "right")],
              rows, size=7.2, row_mm=3.8)
    doc.paragraph(f"Validation session {section['session_file']}, SHA-256 "
                  f"{section['session_sha256']}; calibration applied: "
                  f"{section['calibration_digest']}", size=6.6)
    doc.ensure(62)
    page, top = doc.page, doc.y
    errors_per_pose(page.axes(LEFT_MM + 12, top + 2, RIGHT_MM - LEFT_MM - 14, 50), section)
    doc.y = top + 62


def errors_per_pose(ax: Any, section: dict[str, Any]) -> None:
    """Both passes' errors per validation pose, mm."""
    from station.certificate.plots import _style

    for which, colour, marker in (("uncompensated", UNCOMPENSATED, "o"),
                                  ("compensated", COMPENSATED, "s")):
        values = np.array([np.nan if v is None else v for v in section["errors_mm"][which]])
        rmse = section[which]["rmse_mm"]
        ax.plot(np.arange(1, values.size + 1), values, marker, color=colour, markersize=3,
                label=f"{which} (RMSE {rmse:.4f} mm)")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.axhline(0.0, color="#555555", linewidth=0.6)
    ax.set_xlabel("validation pose", fontsize=7)
    ax.set_ylabel("measured - expected, mm", fontsize=7)
    ax.legend(fontsize=6.5, loc="best", frameon=False)
    _style(ax)
