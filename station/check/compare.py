"""The quick drift check: a few reference poses measured again, against the calibration.

A calibration is a snapshot; robots drift (temperature, wear, a crash, a replaced motor).
`station check` measures n reference poses (default 10) with the ordinary per-pose procedure
and compares each measured cable length with what the current calibration predicts for the
joints measured there (`Calibration.predict_mm`, no refitting):

    e_i = L_measured,i - L_predicted,i,   rmse = sqrt(mean e_i^2),   max = max |e_i|

verdict: ok when rmse <= watch, watch when rmse <= recalibrate, else recalibrate; the
thresholds come from the cell config [check] or default to the calibration's
cross-validated RMSE x 2 and x 4 (what the calibration itself achieved on poses it had not
seen, so "ok" means "as good as when it was made").

The reference poses are chosen once per calibration and stored with it in the registry
(table reference_poses, keyed by the calibration's digest): farthest-point sampling, in the
envelope's scaled joint space, over the calibration's own training poses (poses the cell
reached with the cable clear), starting from the one nearest their centre. Every check of
one calibration measures the same poses, so the registry's trend compares like with like.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from station.errors import StationError
from station.model.calibration import Calibration
from station.model.envelope import farthest_point_indices

WATCH_FACTOR = 2.0
RECALIBRATE_FACTOR = 4.0
VERDICTS = ("ok", "watch", "recalibrate")


@dataclass(frozen=True)
class Thresholds:
    watch_mm: float
    recalibrate_mm: float
    source: str

    def to_json(self) -> dict[str, Any]:
        return {"watch": self.watch_mm, "recalibrate": self.recalibrate_mm, "source": self.source}


def thresholds(calibration: Calibration, watch_mm: float | None = None,
               recalibrate_mm: float | None = None) -> Thresholds:
    """The configured thresholds, else the calibration's CV RMSE x 2 and x 4."""
    cv = (calibration.metrics.get("cv") or {}).get("rmse_mm")
    if (watch_mm is None or recalibrate_mm is None) and cv is None:
        raise StationError("the calibration has no cross-validated RMSE to set the check "
                           "thresholds from; give [check] watch_mm and recalibrate_mm")
    watch = WATCH_FACTOR * float(cv) if watch_mm is None else float(watch_mm)
    recal = RECALIBRATE_FACTOR * float(cv) if recalibrate_mm is None else float(recalibrate_mm)
    if not 0 < watch <= recal:
        raise StationError(f"check thresholds must be 0 < watch ({watch:g} mm) <= recalibrate "
                           f"({recal:g} mm)")
    source = "cell config [check]" if watch_mm is not None and recalibrate_mm is not None \
        else f"calibration CV RMSE x {WATCH_FACTOR:g} and x {RECALIBRATE_FACTOR:g}"
    return Thresholds(watch, recal, source)


def verdict(rmse_mm: float, limits: Thresholds) -> str:
    if rmse_mm <= limits.watch_mm:
        return "ok"
    return "watch" if rmse_mm <= limits.recalibrate_mm else "recalibrate"


def choose_reference_poses(calibration: Calibration, n: int) -> np.ndarray:
    """n of the calibration's training poses spread over its envelope (module docstring)."""
    envelope = calibration.envelope
    if envelope is None:
        raise StationError("the calibration records no envelope (made by an older station): "
                           "identify it again to check it")
    poses = np.asarray(envelope.joints_deg, float)
    if n < 1 or n > poses.shape[0]:
        raise StationError(f"--n must be 1..{poses.shape[0]} (the calibration's poses), got {n}")
    scaled = poses / envelope.scale_deg
    central = int(np.argmin(np.linalg.norm(scaled - scaled.mean(axis=0), axis=1)))
    return poses[farthest_point_indices(scaled, n, central)]


def compare(calibration: Calibration, data: Any, limits: Thresholds) -> dict[str, Any]:
    """The check's figures for measured poses `data` (PoseData)."""
    residual = data.length_mm - calibration.predict_mm(data)
    rmse = float(np.sqrt(np.mean(residual**2)))
    return {
        "verdict": verdict(rmse, limits),
        "rmse_mm": rmse,
        "max_mm": float(np.max(np.abs(residual))),
        "mean_mm": float(np.mean(residual)),
        "thresholds_mm": limits.to_json(),
        "n_poses": int(data.n_poses),
        "residuals_mm": [float(v) for v in residual],
    }
