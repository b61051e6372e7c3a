"""Robust fitting: IRLS weights by hand, outliers without a cap, blocks, drift from visits."""

from __future__ import annotations

import numpy as np
import pytest

from station.identify import robust
from station.identify.drift import fit_drift
from station.identify.robust import blocks, irls, mad_scale, weighted_lstsq, weights


def test_weights_match_a_hand_computed_case():
    r = np.array([0.1, -0.1, 0.2, -0.2, 0.0, 0.5, 5.0])
    # median 0.1; |r - 0.1| = .0 .2 .1 .3 .1 .4 4.9 -> sorted .0 .1 .1 .2 .3 .4 4.9: MAD 0.2
    s = 1.482602218505602 * 0.2
    assert mad_scale(r) == pytest.approx(s, rel=1e-12)
    u = r / s  # 0.33724, -0.33724, 0.67449, -0.67449, 0, 1.68622, 16.8622
    tukey = weights(r, "tukey", s)
    # (1 - (0.33724 / 4.685)^2)^2 = (1 - 0.0051815)^2 = 0.98966
    assert tukey[0] == pytest.approx((1 - (u[0] / 4.685) ** 2) ** 2, rel=1e-12)
    assert tukey[0] == pytest.approx(0.98966, abs=1e-5)
    # (1 - (1.68622 / 4.685)^2)^2 = (1 - 0.129543)^2 = 0.75770
    assert tukey[5] == pytest.approx(0.75770, abs=1e-5)
    assert tukey[6] == 0.0  # beyond c: a gross error gets no weight
    assert tukey[4] == 1.0
    huber = weights(r, "huber", s)
    assert np.all(huber[:5] == 1.0)  # |u| <= 1.345
    assert huber[5] == pytest.approx(1.345 / 1.68622, abs=1e-5)  # 0.79764
    assert huber[6] == pytest.approx(1.345 / 16.8622, abs=1e-5)
    assert np.all(weights(r, "linear", s) == 1.0)


def test_scale_has_a_floor_for_exact_data():
    assert mad_scale(np.zeros(10)) == robust.SCALE_FLOOR_MM


def _line_problem(n=60, bad=(), offset=3.0, seed=1):
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 1.0, n)
    y = 2.0 + 0.5 * x + rng.normal(0.0, 0.02, n)
    y[list(bad)] += offset
    design = np.column_stack([np.ones(n), x])
    return design, y


def test_irls_recovers_a_line_and_flags_every_gross_error_without_a_cap():
    bad = list(range(10, 25))  # 15 of 60 (25 %): more than the old 10 % cap
    design, y = _line_problem(bad=bad)
    start = y - design @ weighted_lstsq(design, y, np.ones(y.size))
    found = irls(lambda w, _: y - design @ weighted_lstsq(design, y, w), start, "tukey")
    assert found.converged
    assert sorted(found.outliers.tolist()) == bad
    assert found.blocks == [(10, 24)]
    b = weighted_lstsq(design, y, found.weights)
    assert b == pytest.approx([2.0, 0.5], abs=0.02)
    assert found.scale_mm == pytest.approx(0.02, rel=0.3)
    # at the fixed point the weighted normal equations hold: X^T W r = 0
    assert np.abs(design.T @ (found.weights * found.residuals_mm)).max() < 1e-3


def test_linear_loss_leaves_the_weights_at_one():
    design, y = _line_problem(bad=[3])
    start = y - design @ weighted_lstsq(design, y, np.ones(y.size))
    found = irls(lambda w, _: pytest.fail("no refit for the linear loss"), start, "linear")
    assert np.all(found.weights == 1.0) and found.iterations == 0


def test_blocks_are_runs_of_consecutive_outliers():
    mask = np.zeros(120, bool)
    mask[40:55] = True  # one block of 15
    mask[[3, 90]] = True  # isolated outliers are not blocks
    mask[100:102] = True
    assert blocks(mask) == [(40, 54), (100, 101)]
    assert blocks(np.ones(5, bool)) == [(0, 4)]
    assert blocks(np.zeros(0, bool)) == []


# -- drift ---------------------------------------------------------------------------------

def _visits(drift_mm, n_poses=132, every=11, noise=0.02, seed=3):
    """A collection of n_poses rows at 10 s per pose, reference visit every `every` rows."""
    rng = np.random.default_rng(seed)
    t = 1.7e9 + 10.0 * np.arange(n_poses)
    reference = np.zeros(n_poses, bool)
    reference[::every] = True
    length = rng.uniform(300.0, 900.0, n_poses)
    length[reference] = 512.0
    progress = (t - t[0]) / (t[-1] - t[0])
    length = length + drift_mm(progress) + rng.normal(0.0, noise, n_poses)
    return t, length, reference


def test_reference_visits_without_drift_report_a_drift_below_the_noise():
    t, length, reference = _visits(lambda p: 0.0 * p)
    fit = fit_drift(t, length, reference)
    assert fit.status == "below_noise", fit.message
    assert fit.n_visits == 12
    assert fit.noise_mm == pytest.approx(0.02, rel=0.5)
    assert np.all(fit.drift_mm(t) == 0.0)
    assert fit.to_json()["status"] == "below_noise"


def test_a_warm_up_creep_is_found_and_its_shape_recovered():
    def creep(p):
        return 0.3 * (1 - np.exp(-3 * p)) / (1 - np.exp(-3))

    t, length, reference = _visits(creep)
    fit = fit_drift(t, length, reference)
    assert fit.found, fit.message
    progress = (t - t[0]) / (t[-1] - t[0])
    assert np.abs(fit.drift_mm(t) - creep(progress)).max() < 0.03
    assert fit.range_mm == pytest.approx(0.3, abs=0.03)


def test_a_gross_reference_visit_does_not_fake_a_drift():
    t, length, reference = _visits(lambda p: 0.0 * p)
    length[np.flatnonzero(reference)[5]] += 2.0
    fit = fit_drift(t, length, reference)
    assert fit.status == "below_noise", fit.message
    assert fit.excluded_visits.tolist() == [np.flatnonzero(reference)[5]]


def test_without_reference_visits_the_drift_could_not_be_estimated():
    fit = fit_drift(None, np.ones(10), None)
    assert fit.status == "no_reference"
    assert "could not be estimated" in fit.to_json()["message"]
    few = np.zeros(10, bool)
    few[[0, 5]] = True
    assert fit_drift(None, np.ones(10), few).status == "no_reference"


def test_without_timestamps_the_row_order_is_the_clock():
    t, length, reference = _visits(lambda p: 0.4 * p)
    fit = fit_drift(np.full(t.size, np.nan), length, reference)
    assert fit.found and fit.clock == "row"
    last_visit = np.flatnonzero(reference)[-1]  # 121 of rows 0..131
    assert fit.range_mm == pytest.approx(0.4 * last_visit / (t.size - 1), abs=0.03)
