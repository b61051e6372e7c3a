"""The numerical base parameter set."""

from __future__ import annotations

import numpy as np
import scipy.linalg

from station.identify.identifiability import base_parameters, pivoted_order
from station.model.held import Held, HoldCause


def test_duplicate_and_zero_columns_are_dropped_with_reasons():
    rng = np.random.default_rng(0)
    a = rng.normal(size=(50, 3))
    jac = np.column_stack([a, a[:, 0] * 2.0 + a[:, 1], np.zeros(50)])
    found = base_parameters(jac, ["p0", "p1", "p2", "combo", "dead"], np.arange(5))
    assert len(found.base) == 3 and 4 not in found.base
    assert found.dropped[4] == Held(HoldCause.NO_EFFECT)
    assert "no effect" in found.dropped[4].reason
    dropped_combo = set(range(4)) - set(found.base.tolist())
    assert len(dropped_combo) == 1
    combo = found.dropped[dropped_combo.pop()]
    assert combo.cause is HoldCause.COMBINATION and len(combo.partners) == 3
    assert combo.reason.endswith("a combination of " + ", ".join(combo.partners))


def test_forced_columns_always_stay():
    rng = np.random.default_rng(1)
    a = rng.normal(size=(40, 2))
    jac = np.column_stack([a[:, 0], a[:, 1], a[:, 0]])  # column 2 duplicates column 0
    found = base_parameters(jac, ["k0", "k1", "anchor"], np.arange(3), forced=np.array([2]))
    assert 2 in found.base and 0 not in found.base
    assert found.dropped[0].partners[0] == "anchor"


def test_condition_number_of_orthogonal_columns_is_one():
    q, _ = np.linalg.qr(np.random.default_rng(2).normal(size=(30, 4)))
    found = base_parameters(q * [1, 10, 100, 1000], list("abcd"), np.arange(4))
    assert abs(found.condition_number - 1.0) < 1e-9


def test_pivoting_matches_lapack_where_there_are_no_ties():
    jac = np.random.default_rng(3).normal(size=(60, 9)) * np.logspace(0, -4, 9)
    order, pivots = pivoted_order(jac)
    _, r, perm = scipy.linalg.qr(jac, mode="economic", pivoting=True)
    np.testing.assert_array_equal(order, perm)
    np.testing.assert_allclose(pivots, np.abs(np.diag(r)), rtol=1e-9)


def test_exact_ties_go_to_the_later_parameter_whatever_the_rounding():
    # Two parameters with the same effect (theta5 and a5 of a spherical wrist at nominal):
    # noise in the last bits must not decide which one is identified.
    rng = np.random.default_rng(4)
    a = rng.normal(size=(50, 3))
    for trial in range(20):
        twin = a[:, 1] * (1.0 + rng.normal(0, 1e-14, 50))
        jac = np.column_stack([a[:, 0], a[:, 1], a[:, 2], twin])
        found = base_parameters(jac, ["p0", "a5", "p2", "theta5"], np.arange(4))
        assert found.base.tolist() == [0, 2, 3], trial
        assert "theta5" in found.dropped[1].partners
