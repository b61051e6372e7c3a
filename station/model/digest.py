"""Identity of a calibration: its digest, the checks every consumer makes with it, and the
check that it belongs to the robot at hand.

A calibration (CAL.json) carries the robot serial and controller it was measured on and a
SHA-256 digest of its content, so a certificate, the registry, a drift check, a validation
and a RAPID module can name exactly which calibration they used, and `evaluate`,
`compensate`, `validate`, `check` and `certify` can refuse an edited file or one robot's
calibration applied to another robot's poses.

The digest is the SHA-256 (hex) of canonical JSON, `json.dumps(content, sort_keys=True,
separators=(",", ":"))`, of the document's content:

- `digest_version` 2 (written since issue 24): everything the calibration *is* (the
  SHA-256 of the data it was identified from, the settings, the parameters, the figures,
  the residuals, the envelope, the robot identity), without `OUTSIDE_DIGEST`: how long the
  fit took (`elapsed_s`), the station version, and the host and wall-clock time it ran at
  (`provenance`). The same data and settings give the same digest on every run, from the
  CLI and the TUI alike.
- no `digest_version` (files written before): the whole document without `digest`, as
  those files computed it, so an old file still verifies as it was written.

Any change of a covered value (or adding a key) changes the digest; re-indenting does not.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from station.errors import StationError

UNKNOWN_SERIALS = frozenset({"", "unknown", "none", "not given", "n/a"})
DIGEST_VERSION = 2
# What a version 2 digest leaves out: how long the fit took, which station version, host and
# wall-clock time made it. They are kept in the file, beside the digest.
OUTSIDE_DIGEST = ("digest", "elapsed_s", "station_version", "provenance")
SHOWN = 12  # hex digits of a digest in messages


def calibration_digest(doc: dict[str, Any]) -> str:
    """SHA-256 hex of the calibration document's content (module docstring)."""
    version = doc.get("digest_version")
    if version is None:
        left_out: tuple[str, ...] = ("digest",)  # files from before issue 24: all of it
    elif version == DIGEST_VERSION:
        left_out = OUTSIDE_DIGEST
    else:
        raise StationError(f"calibration digest_version {version!r} is not known to this "
                           f"station (it knows {DIGEST_VERSION}); update the station")
    content = {k: v for k, v in doc.items() if k not in left_out}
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


@dataclass(frozen=True)
class DigestCheck:
    """What `check_digest` found: the calibration's name (its stored digest, or the digest of
    its content when none is stored), whether one was stored, and the warning to show when
    not ("" when it was)."""

    digest: str
    stored: bool
    warning: str = ""


def check_digest(doc: dict[str, Any], where: str) -> DigestCheck:
    """The one check every consumer of a calibration makes (`read_calibration` calls it):
    a stored digest that does not match the content is a StationError (exit 2: the file was
    changed after it was written); a missing one is a one-line warning, and the calibration
    is named by the digest of its content."""
    computed = calibration_digest(doc)
    stored = doc.get("digest")
    if not stored:
        return DigestCheck(computed, False, (
            f"warning: {where} has no digest (written before digests, or the key was "
            f"removed): its content cannot be checked; it is named {computed[:SHOWN]} by "
            "its content"))
    if stored != computed:
        raise StationError(
            f"{where}: the calibration's content does not match its digest "
            f"{str(stored)[:SHOWN]} (the file was changed after it was written); use the file "
            "as identify or certify wrote it, or identify again")
    return DigestCheck(str(stored), True)


def require_same_calibration(used: str | Sequence[str], certified: str | Sequence[str], *,
                             used_what: str, certified_what: str, advice: str) -> None:
    """StationError (exit 2) naming both digests unless the calibration a validation or a
    check was made with (`used`) is the calibration at hand (`certified`). Each is a digest,
    or the digests one calibration goes by, its own first (`Calibration.digests`: a file from
    before issue 24 stored another). The message: "{used_what} D1, but {certified_what} D2;
    {advice}"."""
    a = [used] if isinstance(used, str) else [d for d in used if d]
    b = [certified] if isinstance(certified, str) else [d for d in certified if d]
    if set(a) & set(b) - {""}:
        return
    first = lambda names: names[0][:SHOWN] if names and names[0] else "(no digest)"  # noqa: E731
    raise StationError(f"{used_what} {first(a)}, but {certified_what} {first(b)}; {advice}")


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
