"""Where a benchmark's figures go: its progress lines, the folder `station bench --out-dir`
names, the Markdown and JSON pair written there, and a figure as a table cell."""

from __future__ import annotations

import json
import sys
from pathlib import Path
from typing import Any

from station.errors import StationError


def log(text: str) -> None:
    """A progress line on stderr (`station bench`, `make bench`'s identify and extrapolation)."""
    print(text, file=sys.stderr, flush=True)


def log_indented(text: str) -> None:
    """A progress line on stdout, indented under its benchmark's heading (`make bench`)."""
    print(f"  {text}", flush=True)


def output_dir(path: Path) -> Path:
    """`path` as a folder to write into, made when missing (StationError naming --out-dir)."""
    if path.exists() and not path.is_dir():
        raise StationError(f"--out-dir {path}: exists and is not a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StationError(f"--out-dir {path}: cannot create ({exc.strerror})") from None
    return path


def write_report(directory: Path, stem: str, markdown: str, doc: dict[str, Any]) -> list[Path]:
    """`stem`.md and `stem`.json in `directory`: the paths written."""
    paths = [directory / f"{stem}.md", directory / f"{stem}.json"]
    try:
        paths[0].write_text(markdown, encoding="utf-8")
        paths[1].write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    except OSError as exc:
        raise StationError(f"{directory}: cannot write {stem} files ({exc.strerror})") from None
    return paths


def number(value: float | None, digits: int = 4, missing: str = "-") -> str:
    """A table cell: `value` with `digits` decimals, `missing` when there is none."""
    return missing if value is None else f"{value:.{digits}f}"
