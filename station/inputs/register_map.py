"""`--map` and `[indicator] register_map`: a built-in name, a fixture name or a TOML file.

The same words mean the same map everywhere: "generic-float32" is the built-in map of the
fake indicator, a name such as "lumel-n31u" is fixtures/indicators/<name>.toml, and
anything else is a path (relative to the cell file for a cell configuration, to the
working folder on the command line).
"""

from __future__ import annotations

from pathlib import Path

from drivers.indicator import GENERIC_FLOAT32, RegisterMap, RegisterMapError
from station.errors import StationError

FIXTURES_DIR = Path(__file__).resolve().parents[2] / "fixtures" / "indicators"
BUILTIN_MAPS = ("generic-float32",)


def fixture_names() -> list[str]:
    return sorted(p.stem for p in FIXTURES_DIR.glob("*.toml"))


def resolve_register_map(name: str, where: str, base: Path | None = None) -> RegisterMap:
    """The `RegisterMap` that `name` means (see the module docstring)."""
    if name in BUILTIN_MAPS:
        return GENERIC_FLOAT32
    given = Path(name)
    candidates = [(base or Path.cwd()) / given] if not given.is_absolute() else [given]
    if given.suffix == "" and "/" not in name:
        candidates.append(FIXTURES_DIR / f"{name}.toml")
    for candidate in candidates:
        if candidate.exists():
            try:
                return RegisterMap.from_toml(candidate)
            except RegisterMapError as exc:
                raise StationError(f"{where}: {exc}") from None
    known = ", ".join([*BUILTIN_MAPS, *[n for n in fixture_names() if n not in BUILTIN_MAPS]])
    raise StationError(
        f"{where}: register map {name!r} is neither a built-in or fixture name ({known}) "
        f"nor an existing TOML file"
    )
