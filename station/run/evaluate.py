"""The evaluate step: a calibration applied to new poses, no refitting (`station evaluate`).

Per pose the nominal and the calibrated residual (predicted minus measured cable length,
mm) and whether the pose lies inside the calibration's validity envelope
(`station.model.envelope`: the joint region it was identified on), with the figures inside
and outside it; the anchor and cable zero fitted to the new poses (`anchor_refit`,
station.identify.anchor: another cell's poses move the anchor far) and the lines to warn
with (`warnings`: another cell's poses, a calibration without a digest).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from station.identify.anchor import refit_anchor
from station.identify.metrics import length_metrics
from station.model.calibration import read_calibration
from station.model.digest import check_same_robot
from station.session.pose_files import load_poses, robot_identity


def evaluate_poses(calibration_path: Path, data_path: Path, *, other_robot: bool = False) -> dict:
    """{n_poses, metrics: {nominal, calibrated}, outside_envelope (a count, None if the
    calibration records no envelope), metrics_by_envelope {inside, outside}, poses [{index,
    nominal_mm, calibrated_mm, inside_envelope, envelope_distance}], robot_check,
    anchor_refit, warnings} for a calibration on new poses.

    Refuses (StationError) a session of a robot whose serial differs from the calibration's
    unless `other_robot` (station.model.digest.check_same_robot)."""
    calibration = read_calibration(calibration_path)  # exit 2 when edited after written
    robot_check = check_same_robot(
        calibration.robot_serial, robot_identity(data_path).robot_serial,
        other_robot=other_robot, target=f"session {data_path}",
    )
    data = load_poses(data_path)
    refit = refit_anchor(calibration, data)
    nominal = calibration.predict_mm(data, calibrated=False) - data.length_mm
    calibrated = calibration.predict_mm(data) - data.length_mm
    envelope = calibration.envelope
    inside = None if envelope is None else envelope.contains(data.joints_deg)
    distance = None if envelope is None else envelope.distance(data.joints_deg)
    poses = [
        {
            "index": i,
            "nominal_mm": float(nominal[i]),
            "calibrated_mm": float(calibrated[i]),
            "inside_envelope": None if inside is None else bool(inside[i]),
            "envelope_distance": None if distance is None else float(distance[i]),
        }
        for i in range(data.n_poses)
    ]

    def split(mask: np.ndarray) -> dict | None:
        if not mask.any():
            return None
        return {"n_poses": int(mask.sum()), "nominal": length_metrics(nominal[mask]),
                "calibrated": length_metrics(calibrated[mask])}

    return {
        "n_poses": data.n_poses,
        "method": calibration.method,
        "model": calibration.model,
        "metrics": {"nominal": length_metrics(nominal), "calibrated": length_metrics(calibrated)},
        "outside_envelope": None if inside is None else int(np.sum(~inside)),
        "metrics_by_envelope": None
        if inside is None
        else {"inside": split(inside), "outside": split(~inside)},
        "envelope_radius": None if envelope is None else envelope.radius,
        "poses": poses,
        "calibration_digest": calibration.digest,
        "digest_stored": not calibration.digest_warning,
        "robot_check": robot_check,
        "anchor_refit": None if refit is None else refit.to_json(),
        "warnings": [w for w in (calibration.digest_warning,
                                 "" if refit is None else refit.warning()) if w],
    }
