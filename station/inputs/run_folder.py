"""A run folder (`station run --out DIR`) is a record: one run per folder, one writer.

`claim_run_folder(out, force=..., resume=...)` is entered before any device starts:

- DIR holding an earlier run (its session, flight, plans, calibrations, certificate or
  summary) is exit 2, unless `--force`, which moves everything in it into
  `DIR/archived/<UTC time>/` first (station.inputs.records.archive) and says where, or
  `--resume`, which needs the flight it continues (DIR/flying.h5);
- a second process on the same DIR is exit 2 while the first holds it (an exclusive
  flock on the folder itself, so no lock file is left behind);
- a folder this claim created is removed again when the run fails before writing
  anything in it (bad input leaves nothing behind).
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from station.errors import StationError
from station.inputs.records import ARCHIVE_FOLDER, archive

RUN_FILES = ("session.h5", "flying.h5", "plan.csv", "plan-flying.csv", "run-summary.json",
             "calibration-joints.json", "calibration-cartesian.json", "certificate.json",
             "certificate.pdf", "calibration.json", "validation.json", "validation.h5")


@dataclass
class ClaimedFolder:
    """The folder a run writes into, and what --force moved aside: (old, new) paths."""

    path: Path
    archived: list[tuple[Path, Path]] = field(default_factory=list)


def earlier_run(out: Path) -> list[Path]:
    """What in `out` an earlier run wrote (RUN_FILES, and any other entry but archived/)."""
    if not out.is_dir():
        return []
    return sorted(p for p in out.iterdir()
                  if p.name != ARCHIVE_FOLDER and not p.name.startswith(".station-probe-"))


@contextmanager
def claim_run_folder(out: Path, *, force: bool = False, resume: bool = False
                     ) -> Iterator[ClaimedFolder]:
    """Hold `out` for one run (module docstring); StationError (exit 2) before any work."""
    out = Path(out)
    if force and resume:
        raise StationError("--force archives an earlier run, --resume continues it: give one "
                           "of them")
    if resume and not (out / "flying.h5").is_file():
        raise StationError(f"{out / 'flying.h5'}: no flying collection to resume (--resume "
                           f"restarts a killed flight in DIR)")
    created = not out.exists()
    try:
        out.mkdir(exist_ok=True)
    except OSError as exc:
        raise StationError(f"{out}: cannot create the output folder "
                           f"({exc.strerror or exc})") from None
    fd = os.open(out, os.O_RDONLY)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise StationError(f"{out}: another station run is writing into this folder; wait "
                               f"for it or choose another --out") from None
        claimed = ClaimedFolder(out)
        used = earlier_run(out)
        if used and not resume:
            if not force:
                names = ", ".join(p.name for p in used[:4]) + (", ..." if len(used) > 4 else "")
                raise StationError(
                    f"{out}: holds an earlier run ({names}); a run folder is a record, never "
                    f"overwritten: choose another --out, or pass --force to move it into "
                    f"{out / ARCHIVE_FOLDER}/<UTC time>/ first")
            claimed.archived = archive(used)
        try:
            yield claimed
        except BaseException:
            if created and not any(out.iterdir()):
                out.rmdir()
            raise
    finally:
        os.close(fd)
