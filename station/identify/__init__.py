"""Identification: one front end (`calibrate`), one estimator per module, one Result type.

settings.py (the vocabulary, parsed once) -> fit.py (steps 1-3) -> choose.py (screening,
term families, base set) -> joint_drift.py -> crossval.py -> record.py (the Calibration);
calibrate.py is the front door, methods/ the estimators (`ekf`, `bas`, `ukf`, `pso`,
`rbf`, `lm`, `de`, `slm`, `ukf-slm`, the default; `station.identify.methods`).
"""

from __future__ import annotations

from station.identify.methods import Estimator, get_estimator
from station.identify.problem import Problem
from station.identify.result import Result
from station.identify.settings import DEFAULT_METHOD, METHODS, Method


def gauss_newton_stage(method: Method | str) -> Method:
    """The Gauss-Newton-family method that refines a `method`'s answer in the robust fit's
    IRLS steps and the joint drift fit: LM for `lm`, SLM for every other method."""
    return Method(method).gauss_newton_stage


__all__ = ["DEFAULT_METHOD", "METHODS", "Estimator", "Method", "Problem", "Result",
           "gauss_newton_stage", "get_estimator"]
