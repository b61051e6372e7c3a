"""The benchmarks' inputs: the default data, and the one parser of a comma list, for the
command line (`station bench ... --seeds 0,1,2`) and for `make bench`'s environment
variables (BENCH_*_SEEDS=0,1)."""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

from station.errors import StationError

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_DATA = ROOT / "fixtures" / "robotcali" / "robotcali_120.csv"
SIM_CONFIG = ROOT / "fixtures" / "cells" / "sim.toml"  # the virtual cell

Item = TypeVar("Item")


def parse_list(text: str, option: str, kind: Callable[[str], Item], what: str = "numbers", *,
               positive: bool = False, required: bool = False,
               at_least: float | None = None) -> tuple[Item, ...]:
    """The items of a comma list (blank items skipped). StationError naming `option`:
    "comma-separated `what`" when an item is not of `kind`, when the list is empty
    (`required`) or when an item is below `at_least`; "every value must be > 0" when an
    item is not > 0 (`positive`)."""
    wrong = StationError(f"{option} {text!r}: comma-separated {what}")
    try:
        values = tuple(kind(v.strip()) for v in text.split(",") if v.strip())
    except ValueError:
        raise wrong from None
    if (required and not values) or (at_least is not None
                                     and any(v < at_least for v in values)):  # type: ignore[operator]
        raise wrong
    if positive and any(not v > 0 for v in values):  # type: ignore[operator]
        raise StationError(f"{option} {text!r}: every value must be > 0")
    return values


def data_path(given: Path | None) -> Path:
    """The poses a benchmark reads: `given`, else DEFAULT_DATA (StationError when absent)."""
    if given is not None:
        return given
    if not DEFAULT_DATA.is_file():
        raise StationError(f"default data {DEFAULT_DATA} is not here; pass --data CSV")
    return DEFAULT_DATA


def env_list(name: str, default: str, kind: Callable[[str], Item]) -> tuple[Item, ...]:
    """A comma list from the environment variable `name` (`default` when unset)."""
    return parse_list(os.environ.get(name, default), name, kind)


def env_number(name: str, default: str, kind: Callable[[str], Item]) -> Item:
    """One number from the environment variable `name` (`default` when unset)."""
    text = os.environ.get(name, default)
    try:
        return kind(text)
    except ValueError:
        raise StationError(f"{name}={text!r}: not a number") from None
