"""Identity of a calibration: its digest, and the check that it belongs to the robot at hand.

A calibration (CAL.json) carries the robot serial and controller it was measured on and a
SHA-256 digest of its own content, so a certificate, the registry and a drift check can name
exactly which calibration they used, and `evaluate`, `compensate` and `validate` can refuse
to apply one robot's calibration to another robot's poses.

The digest is the SHA-256 (hex) of the document without its `digest` key, serialised as
canonical JSON: `json.dumps(doc, sort_keys=True, separators=(",", ":"))`. Any change to
a value (or adding a key) changes the digest; re-indenting the file does not.
"""

from __future__ import annotations

import hashlib
import json
from pathlib import Path
from typing import Any

from station.errors import StationError

UNKNOWN_SERIALS = frozenset({"", "unknown", "none", "not given", "n/a"})


def calibration_digest(doc: dict[str, Any]) -> str:
    """SHA-256 hex of the calibration document without its `digest` key (canonical JSON)."""
    content = {k: v for k, v in doc.items() if k != "digest"}
    canonical = json.dumps(content, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()


def with_digest(doc: dict[str, Any]) -> dict[str, Any]:
    """A copy of `doc` with its `digest` key set to `calibration_digest(doc)`."""
    return {**doc, "digest": calibration_digest(doc)}


def digest_matches(doc: dict[str, Any]) -> bool | None:
    """True if the stored digest matches the content, False if not, None if there is none."""
    stored = doc.get("digest")
    if not stored:
        return None
    return stored == calibration_digest(doc)


def known_serial(serial: object) -> str | None:
    """The serial as a string, or None when it is missing or a placeholder like "unknown"."""
    if serial is None:
        return None
    text = str(serial).strip()
    return None if text.lower() in UNKNOWN_SERIALS else text


def check_same_robot(
    calibration_serial: object,
    target_serial: object,
    *,
    other_robot: bool = False,
    target: str = "session",
) -> dict[str, Any]:
    """Refuse to apply a calibration to another robot's poses unless the user says so.

    `calibration_serial` is CAL.json's `robot_serial`; `target_serial` is the robot serial of
    the session or cell the calibration is applied to; `target` names it in the message
    ("session", "cell", "validation session"). Raises StationError (one line, exit 2) when
    both serials are known and differ and `other_robot` is False. Returns the record to put in
    the command's JSON output under `robot_check`:
    {calibration_robot_serial, robot_serial, same_robot (True/False/None if a serial is
    unknown), other_robot (the flag as given)}.
    """
    cal = known_serial(calibration_serial)
    tgt = known_serial(target_serial)
    same = None if cal is None or tgt is None else cal == tgt
    if same is False and not other_robot:
        raise StationError(
            f"the calibration is for robot serial {cal!r} but the {target} is from robot serial "
            f"{tgt!r}; pass --other-robot to apply it anyway"
        )
    return {
        "calibration_robot_serial": cal,
        "robot_serial": tgt,
        "same_robot": same,
        "other_robot": bool(other_robot),
    }


def add_other_robot_flag(parser: Any) -> None:
    """The `--other-robot` option, worded the same in every command that applies a calibration."""
    parser.add_argument(
        "--other-robot",
        action="store_true",
        help="apply the calibration even though the session/cell is from a robot with another "
        "serial (recorded in the output JSON)",
    )


def sha256_file(path: str | Path) -> str:
    """SHA-256 (hex) of a file's bytes; StationError if it cannot be read."""
    path = Path(path)
    digest = hashlib.sha256()
    try:
        with path.open("rb") as handle:
            for block in iter(lambda: handle.read(1 << 20), b""):
                digest.update(block)
    except FileNotFoundError:
        raise StationError(f"{path}: no such file") from None
    except OSError as exc:
        raise StationError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return digest.hexdigest()
