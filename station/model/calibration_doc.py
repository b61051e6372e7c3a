"""A calibration JSON's numbers: the right shapes, finite values, consistent anchor.

`station.model.calibration.read_calibration` calls `check_calibration_doc` on the parsed
document before building a `Calibration`, so a hand-edited or truncated file (a short
`values` array, a NaN, `anchor_mm: "x"`) is one line naming the field, never a reshape
traceback or NaN figures written on into other files.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from station.errors import StationError
from station.model.parameters import ANCHOR, N_PARAMETERS

ANCHOR_TOLERANCE_MM = 1e-6  # anchor_mm repeats values[anchor] (display units are mm)


def check_calibration_doc(doc: dict[str, Any], where: str, n_terms: int = 0) -> None:
    """Raise StationError naming the first malformed field of a calibration document
    (`n_terms`: the parameters its term families add to the 31 geometric ones)."""
    size = N_PARAMETERS + n_terms
    for key in ("values", "base_values"):
        _vector(doc, key, size, where)
    params = doc.get("parameters")
    if not isinstance(params, list) or len(params) != size:
        got = len(params) if isinstance(params, list) else type(params).__name__
        raise StationError(f"{where}: parameters must list {size} entries, got {got}")
    for k, entry in enumerate(params):
        if not isinstance(entry, dict):
            raise StationError(f"{where}: parameters[{k}] is not an object")
        sigma = entry.get("sigma")
        if sigma is not None and not _finite_number(sigma):
            raise StationError(
                f"{where}: parameters[{k}] ({entry.get('name', '?')}) sigma {sigma!r} is not a "
                f"finite number or null"
            )
        if not isinstance(entry.get("identified"), bool):
            raise StationError(f"{where}: parameters[{k}] identified must be true or false")
    for key in ("sigma_values", "prior_sigma_values", "chosen_prior_sigma_values"):
        series = doc.get(key)  # optional: files since issue 24
        if series is not None and not (
            isinstance(series, list) and len(series) == size
            and all(v is None or _finite_number(v) for v in series)
        ):
            raise StationError(f"{where}: {key} must list {size} finite numbers or nulls")
    anchor = _vector(doc, "anchor_mm", 3, where)
    values = np.array(doc["values"], float)
    if np.max(np.abs(anchor - values[ANCHOR])) > ANCHOR_TOLERANCE_MM:
        raise StationError(
            f"{where}: anchor_mm {anchor.tolist()} differs from the anchor in values "
            f"{values[ANCHOR].tolist()} (the file was edited?)"
        )
    n_poses = doc.get("n_poses")
    if not isinstance(n_poses, int) or isinstance(n_poses, bool) or n_poses < 1:
        raise StationError(f"{where}: n_poses {n_poses!r} is not a positive integer")
    condition = doc.get("condition_number")
    if not isinstance(condition, int | float) or isinstance(condition, bool):
        raise StationError(f"{where}: condition_number {condition!r} is not a number")
    if not _finite_number(doc.get("elapsed_s")):
        raise StationError(f"{where}: elapsed_s {doc.get('elapsed_s')!r} is not a finite number")
    metrics = doc.get("metrics")
    if not isinstance(metrics, dict):
        raise StationError(f"{where}: metrics must be an object")
    for name, figures in metrics.items():
        if figures is None:
            continue
        if not isinstance(figures, dict) or not all(map(_finite_number, figures.values())):
            raise StationError(f"{where}: metrics.{name} must hold finite numbers, got {figures!r}"
                               [:300])
    residuals = doc.get("residuals_mm") or {}
    if not isinstance(residuals, dict):
        raise StationError(f"{where}: residuals_mm must be an object")
    for name, series in residuals.items():
        if series is not None and not (
            isinstance(series, list) and all(map(_finite_number, series))
        ):
            raise StationError(f"{where}: residuals_mm.{name} must be a list of finite numbers")


def _finite_number(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def _vector(doc: dict[str, Any], key: str, size: int, where: str) -> np.ndarray:
    value = doc.get(key)
    if not isinstance(value, list):
        raise StationError(f"{where}: {key} must be a list of {size} numbers, got {value!r}"[:300])
    if len(value) != size:
        raise StationError(f"{where}: {key} has {len(value)} numbers, expected {size}")
    bad = [i for i, v in enumerate(value) if not _finite_number(v)]
    if bad:
        raise StationError(
            f"{where}: {key}[{bad[0]}] = {value[bad[0]]!r} is not a finite number"
        )
    return np.array(value, float)
