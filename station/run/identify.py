"""The identify step on a pose file: the geometry it records, the settings, the fit, the
robot identity stamped on the calibration."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any


@dataclass(frozen=True)
class Identified:
    """One identification of a session: the calibration, the settings it was made with
    and the geometry they came from (`station.run.geometry`)."""

    calibration: Any  # station.model.calibration.Calibration
    settings: Any  # station.identify.calibrate.Settings
    geometry: Any  # station.run.geometry.IdentificationGeometry


def identify_session(path: Path, *, method: str, model: str, cv_folds: int = 10,
                     seed: int = 0, out: Path | None = None, progress: Any = None
                     ) -> Identified:
    """The identify step on a session file: the geometry it records, the robot identity
    stamped on the calibration, written to `out` when given. progress(text, fraction):
    the fit's stages as they start (`station.identify.calibrate.calibrate`)."""
    from station.datafiles.identity import robot_identity
    from station.datafiles.poses import load_poses
    from station.identify.calibrate import calibrate
    from station.run.geometry import geometry_for

    geometry = geometry_for(path)
    settings = geometry.settings(method=method, model=model, cv_folds=cv_folds, seed=seed)
    calibration = calibrate(load_poses(path), settings, progress=progress)
    identity = robot_identity(path)
    calibration.robot_serial, calibration.controller = identity.robot_serial, identity.controller
    if out is not None:
        calibration.write(out)
    return Identified(calibration, settings, geometry)
