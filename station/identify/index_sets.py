"""Sets of row and parameter indices: numpy's set routines (setdiff1d, union1d, isin, ...)
without them, because the first call of any imports numpy.ma (np.unique asks whether its
input is masked), a tenth of numpy's own import time at the command line. Each returns
what its numpy namesake does for integer indices: sorted, each once.
"""

from __future__ import annotations

import numpy as np


def sorted_unique(values: np.ndarray) -> np.ndarray:
    """np.unique(values) for integers."""
    flat = np.sort(np.asarray(values).ravel())
    if flat.size == 0:
        return flat
    return flat[np.r_[True, flat[1:] != flat[:-1]]]


def contains(values: np.ndarray, members: np.ndarray) -> np.ndarray:
    """np.isin(values, members): whether each of `values` is one of `members`."""
    values = np.asarray(values)
    members = sorted_unique(members)
    if members.size == 0:
        return np.zeros(values.shape, bool)
    at = np.clip(np.searchsorted(members, values), 0, members.size - 1)
    return members[at] == values


def difference(values: np.ndarray, remove: np.ndarray) -> np.ndarray:
    """np.setdiff1d(values, remove): the distinct `values` not in `remove`, sorted."""
    distinct = sorted_unique(values)
    return distinct[~contains(distinct, remove)]


def others(n: int, rows: np.ndarray) -> np.ndarray:
    """np.setdiff1d(np.arange(n), rows): 0 .. n-1 without `rows`."""
    keep = np.ones(n, bool)
    keep[np.asarray(rows, int)] = False
    return np.flatnonzero(keep)


def union(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.union1d(a, b)."""
    return sorted_unique(np.concatenate([np.ravel(a), np.ravel(b)]))


def intersection(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """np.intersect1d(a, b)."""
    distinct = sorted_unique(a)
    return distinct[contains(distinct, b)]
