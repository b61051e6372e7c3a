"""How the benchmarks take their timings: a call repeated within a time budget, and a
percentile read off sorted values."""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from typing import Any


def run_times(run: Callable[[], Any], repeats: int, budget_s: float = math.inf
              ) -> tuple[list[float], Any]:
    """(wall times in s, last return value) of up to `repeats` runs of `run`, stopping once
    the runs have used `budget_s` (at least one run)."""
    times: list[float] = []
    value = None
    while len(times) < repeats and (not times or sum(times) < budget_s):
        start = time.perf_counter()
        value = run()
        times.append(time.perf_counter() - start)
    return times, value


def percentile(sorted_values: list[float], q: float) -> float:
    """The value at fraction `q` (0 to 1) of `sorted_values` (nearest rank, no interpolation)."""
    return sorted_values[min(len(sorted_values) - 1, int(q * len(sorted_values)))]
