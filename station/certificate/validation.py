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
`station verify --validation V.h5` rebuilds the section and compares it; the PDF draws
it (`station.certificate.pdf`: the before/after table, the per-pose plot of both errors
from `plots.errors_per_pose`, the session's hash).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from station import validate  # lazy (PEP 562): scipy loads when a section is computed
from station.model.digest import require_same_calibration, sha256_file

FIGURES = ("rmse_mm", "mean_abs_mm", "max_mm", "n_measured", "repeatability_mm")


def validation_section(path: str | Path, calibration: Any = None,
                       aliases: Sequence[str] = ()) -> dict[str, Any]:
    """The section for the validation session at `path` (module docstring); `aliases`:
    other digests the calibration went by (`Calibration.digests` before it was stamped with
    the session's identity)."""
    path = Path(path)
    plan, figures = validate.evaluation.evaluate_session(path)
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
