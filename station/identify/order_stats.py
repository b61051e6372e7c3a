"""The median and quantiles of 1-D data as numpy computes them (np.median; np.quantile,
its default linear method), to the last bit, without numpy's own: their first call imports
numpy.ma (they ask whether the input is masked), a tenth of numpy's own import time at the
command line. NaN in the data gives NaN, as numpy's do.
"""

from __future__ import annotations

import numpy as np


def median(values: np.ndarray) -> float:
    """np.median of the flattened values."""
    x = np.sort(np.asarray(values, float).ravel())
    n = x.size
    if n == 0 or np.isnan(x[-1]):
        return float("nan")
    middle = n // 2
    return float(x[middle]) if n % 2 else float((x[middle - 1] + x[middle]) / 2.0)


def quantile(values: np.ndarray, q: float | list[float] | np.ndarray) -> np.ndarray:
    """np.quantile(values, q) of the flattened values (the linear method: the sorted
    values at the virtual index (n - 1) q, interpolated as numpy's _lerp does)."""
    x = np.sort(np.asarray(values, float).ravel())
    q = np.asarray(q, float)
    scalar = q.ndim == 0
    q = np.atleast_1d(q)
    n = x.size
    if n == 0 or np.isnan(x[-1]):
        out = np.full(q.shape, np.nan)
        return out[0] if scalar else out
    virtual = (n - 1) * q
    previous = np.floor(virtual)
    following = previous + 1
    above, below = virtual >= n - 1, virtual < 0
    previous[above], following[above] = -1, -1
    previous[below], following[below] = 0, 0
    previous, following = previous.astype(np.intp), following.astype(np.intp)
    gamma = virtual - previous
    a, b = x[previous], x[following]
    difference = b - a
    out = a + difference * gamma
    upper = gamma >= 0.5
    out[upper] = (b - difference * (1 - gamma))[upper]
    return out[0] if scalar else out
