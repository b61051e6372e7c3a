"""The one rule for an output that already exists (README "Records and overwrites").

Records are what a plant audits: sessions (S.h5; V.h5 and CHECK.h5 with the V.json and
CHECK.json that hold their figures), certificates (certificate.json, certificate.pdf and
the calibration.json beside them) and the registry's entries. A record is never
overwritten: a command refuses an existing one (exit 2, before any work) unless `--force`,
and then moves the old one into `archived/<UTC time>/` in its own folder and says where
(`archive`). The registry only ever adds rows.

Derived files are made again from the records at will: CAL.json (`identify`), EVAL.json,
the compensation outputs, plan and exported CSVs, plots. An existing one is refused
(exit 2) unless `--force`, which replaces it.
"""

from __future__ import annotations

import datetime as dt
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from station.errors import StationError

ARCHIVE_FOLDER = "archived"


def refuse_existing(paths: Sequence[Path], what: str, *, force: bool, record: bool) -> list[Path]:
    """The outputs in `paths` that exist: StationError naming the first unless `force`.
    `record`: the outputs are records (archived by --force), else derived (replaced)."""
    existing = [Path(p) for p in paths if Path(p).exists()]
    if existing and not force:
        then = (f"pass --force to move the old one into {existing[0].parent / ARCHIVE_FOLDER}/ "
                "and write a new one" if record else "pass --force to replace it")
        kind = "a record, never replaced" if record else "derived"
        raise StationError(f"{existing[0]}: already exists (the {what} is {kind}); choose "
                           f"another --out, or {then}")
    return existing


def archive(paths: Sequence[Path], now: dt.datetime | None = None) -> list[tuple[Path, Path]]:
    """Move existing records into `archived/<UTC time>/` of their folder (one folder for
    all of them; `-2`, `-3` ... when that time is taken); the (old, new) path of each."""
    paths = [Path(p) for p in paths if Path(p).exists()]
    if not paths:
        return []
    stamp = (now or dt.datetime.now(dt.UTC)).astimezone(dt.UTC).strftime("%Y%m%dT%H%M%SZ")
    base = paths[0].parent / ARCHIVE_FOLDER
    folder, n = base / stamp, 1
    while folder.exists():
        n += 1
        folder = base / f"{stamp}-{n}"
    try:
        folder.mkdir(parents=True)
        moves = []
        for path in paths:
            target = folder / path.name
            os.replace(path, target)
            moves.append((path, target))
    except OSError as exc:
        raise StationError(f"{folder}: cannot archive the old files there "
                           f"({exc.strerror or exc}); nothing was overwritten") from None
    return moves


def archived_line(moves: Sequence[tuple[Path, Path]], what: str) -> str:
    """The line that says where an archived record went ("" when nothing was archived)."""
    if not moves:
        return ""
    return f"archived the old {what} to {moves[0][1].parent}/"


def add_force_option(parser: Any, what: str, *, record: bool = False) -> None:
    """--force, worded by the rule in every command (an argparse parser)."""
    parser.add_argument(
        "--force", action="store_true",
        help=f"an existing {what} is moved into archived/<UTC time>/ beside it first "
        "(without --force: exit 2, a record is never replaced)" if record else
        f"replace an existing {what} (without --force: exit 2)")
