"""A cell configuration's values: each has the type, length and finiteness of its default.

`station.config.cell` parses the TOML (or a session's stored JSON) into dataclasses;
`check_cell_config` then walks every section and refuses a value whose kind differs
from the field's default (a string where three numbers belong, `anchor_mm = "x"`), a
non-finite number (TOML allows `nan` and `inf`), or a cable range that is not
0 < min < max.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

from station.errors import StationError


def check_cell_config(config: Any, where: str) -> None:
    """Raise StationError naming the first bad value of a `CellConfig`."""
    for section in dataclasses.fields(config):
        value = getattr(config, section.name)
        if dataclasses.is_dataclass(value):
            _check_section(value, f"{where}: [{section.name}]")
    low, high = config.geometry.cable_range_mm
    if not 0 < low < high:
        raise StationError(
            f"{where}: [geometry] cable_range_mm must be [min, max] with 0 < min < max, "
            f"got [{low:g}, {high:g}]"
        )


def _check_section(section: Any, where: str) -> None:
    defaults = type(section)()
    for field in dataclasses.fields(section):
        value, default = getattr(section, field.name), getattr(defaults, field.name)
        label = f"{where} {field.name}"
        if default is None:  # optional: None, or a value of the annotated kind
            if value is not None:
                _check_optional(value, str(field.type), label)
            continue
        if isinstance(default, tuple):
            if not isinstance(value, tuple) or len(value) != len(default):
                raise StationError(
                    f"{label}: expected a list of {len(default)} numbers, got {value!r}"[:300]
                )
            _check_numbers(value, label)
        elif isinstance(default, bool):
            if not isinstance(value, bool):
                raise StationError(f"{label}: expected true or false, got {value!r}"[:300])
        elif isinstance(default, float):
            _check_numbers((value,), label)
        elif isinstance(default, int) and (not isinstance(value, int) or isinstance(value, bool)):
            raise StationError(f"{label}: expected an integer, got {value!r}"[:300])
        elif isinstance(default, str) and not isinstance(value, str):
            raise StationError(f"{label}: expected a string, got {value!r}"[:300])


def _check_optional(value: Any, annotation: str, label: str) -> None:
    if "float" in annotation:
        _check_numbers((value,), label)
    elif "int" in annotation and (not isinstance(value, int) or isinstance(value, bool)):
        raise StationError(f"{label}: expected an integer, got {value!r}"[:300])
    elif "str" in annotation and not isinstance(value, str):
        raise StationError(f"{label}: expected a string, got {value!r}"[:300])


def _check_numbers(values: tuple, label: str) -> None:
    for v in values:
        if not isinstance(v, int | float) or isinstance(v, bool):
            raise StationError(f"{label}: {v!r} is not a number")
        if not math.isfinite(v):
            raise StationError(f"{label}: {v!r} is not a finite number")
