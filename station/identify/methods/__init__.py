"""The estimators, one per module; every one defines `estimate(problem, x0, *, seed) -> Result`,
and one whose search starts differently from a nearby fit's answer `estimate_warm` too.

Methods (the paper's Table I numbering in brackets): `ekf` [M1], `bas` [M2], `ukf` [M3],
`pso` [M4], `rbf` [M5], `lm` [M6], `de` [M7], `slm` [M8], `ukf-slm` [M9, default]. A
module is imported when its method is first asked for (`get_estimator`): scipy, filterpy
and the population methods cost start-up time a command that does not use them should not
pay.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable

from station.errors import StationError
from station.identify.result import Result
from station.identify.settings import Method, choose

Estimator = Callable[..., Result]


def module_of(method: Method) -> str:
    """The module that implements `method` (`ukf-slm`: station.identify.methods.ukf_slm)."""
    return f"{__name__}.{method.value.replace('-', '_')}"


def get_estimator(method: Method | str, *, warm: bool = False) -> Estimator:
    """The `estimate` function of a method, or a StationError naming the known ones;
    `warm`: for a start that is a nearby fit's answer (a refit at another sigma_L or
    weights, a nested model, a CV fold), the method's `estimate_warm` where it has one."""
    method = choose(Method, method, "method")
    try:
        module = importlib.import_module(module_of(method))
    except ModuleNotFoundError as exc:
        raise StationError(f"method {method.value!r} is not available in this build "
                           f"({exc})") from None
    return getattr(module, "estimate_warm", module.estimate) if warm else module.estimate


__all__ = ["Estimator", "get_estimator", "module_of"]
