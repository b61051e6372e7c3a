"""Identification: one front end (`calibrate`), one estimator per module, one Result type.

settings.py (the vocabulary, parsed once) -> fit.py (steps 1-3) -> choose.py (screening,
term families) -> joint_drift.py -> crossval.py -> record.py (the Calibration), with
base_set.py (the identifiable parameters); calibrate.py is the front door, methods/ the
estimators (`ekf`, `bas`, `ukf`, `pso`, `rbf`, `lm`, `de`, `slm`, `ukf-slm`, the
default). The names below are resolved on first use (PEP 562): the face imports none of
its modules.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.lazy_face import lazy_face

if TYPE_CHECKING:
    from station.identify.methods import Estimator, get_estimator
    from station.identify.problem import Problem
    from station.identify.result import Result
    from station.identify.settings import DEFAULT_METHOD, METHODS, Method

_EXPORTS = {
    "DEFAULT_METHOD": "settings",
    "METHODS": "settings",
    "Method": "settings",
    "Estimator": "methods",
    "get_estimator": "methods",
    "Problem": "problem",
    "Result": "result",
}

__all__ = ["DEFAULT_METHOD", "METHODS", "Estimator", "Method", "Problem", "Result",
           "get_estimator"]


__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
