"""Loading a calibration to apply it: the Calibration, its digest and the robot it is for.

`compensate` and `validate` name the calibration they applied by its SHA-256 digest
(`station.model.digest`, the digest CAL.json carries; computed when an older file has none) and
refuse a file whose stored digest does not match its content (edited after `identify`),
a calibration of another robot model than the one asked for, and (through
`station.model.digest.check_same_robot`) one of another robot serial.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from station.errors import StationError
from station.model.calibration import Calibration, read_calibration
from station.model.digest import calibration_digest, digest_matches, known_serial


def load_calibration(path: Path, robot: str | None = None) -> tuple[Calibration, dict[str, Any]]:
    """The calibration at `path` and its identity record {path, digest, digest_stored,
    robot, robot_model, robot_serial, method, model}; StationError if it is for another
    robot model than `robot` (a key such as "irb120") or its digest does not match."""
    calibration = read_calibration(path)
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    if digest_matches(doc) is False:
        raise StationError(
            f"{path}: the stored digest does not match the content (the file was changed "
            f"after it was written)"
        )
    model = calibration.layout.robot
    if robot is not None and robot != calibration.robot:
        raise StationError(
            f"{path}: a calibration of robot {calibration.robot!r} ({model.model}), not of "
            f"{robot!r}"
        )
    return calibration, {
        "path": str(path),
        "digest": doc.get("digest") or calibration_digest(doc),
        "digest_stored": bool(doc.get("digest")),
        "robot": calibration.robot,
        "robot_model": model.model,
        "robot_serial": known_serial(doc.get("robot_serial")),
        "method": calibration.method,
        "model": calibration.model,
    }
