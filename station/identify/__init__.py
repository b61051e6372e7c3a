"""Identification: one front end (`calibrate`), one estimator per module, one Result type.

Methods (the paper's Table I numbering in brackets): `ekf` [M1], `bas` [M2], `ukf` [M3],
`pso` [M4], `rbf` [M5], `lm` [M6], `de` [M7], `slm` [M8], `ukf-slm` [M9, default].
Every estimator module defines `estimate(problem, x0, *, seed) -> Result`.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from station.errors import StationError
from station.identify.problem import Problem
from station.identify.result import Result

METHOD_MODULES = {
    "ekf": "station.identify.ekf",
    "bas": "station.identify.bas",
    "ukf": "station.identify.ukf",
    "pso": "station.identify.pso",
    "rbf": "station.identify.rbf",
    "lm": "station.identify.lm",
    "de": "station.identify.de",
    "slm": "station.identify.slm",
    "ukf-slm": "station.identify.ukf_slm",
}
METHODS = tuple(METHOD_MODULES)
DEFAULT_METHOD = "ukf-slm"

Estimator = Callable[..., Result]


def get_estimator(method: str) -> Estimator:
    """The `estimate` function of a method, or a StationError naming the known ones."""
    if method not in METHOD_MODULES:
        raise StationError(f"unknown method {method!r} (choose {', '.join(METHODS)})")
    try:
        module = importlib.import_module(METHOD_MODULES[method])
    except ModuleNotFoundError as exc:
        raise StationError(f"method {method!r} is not available in this build ({exc})") from None
    return module.estimate


def gauss_newton_stage(method: str) -> str:
    """The Gauss-Newton-family method that refines a `method`'s answer in the robust fit's
    IRLS steps and the joint drift fit: LM for `lm`, SLM for every other method."""
    return "lm" if method == "lm" else "slm"


__all__ = ["DEFAULT_METHOD", "METHODS", "Problem", "Result", "gauss_newton_stage",
           "get_estimator"]
