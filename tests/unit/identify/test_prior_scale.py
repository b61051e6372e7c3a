"""The prior's scale by type-II maximum likelihood: MacKay's fixed point recovers the scale
a linear model's parameters were drawn with, and it is the evidence's maximum."""

from __future__ import annotations

import numpy as np
import pytest

from station.identify import prior_scale


def linear_case(scales: dict[str, float], seed: int, n: int = 400, noise: float = 0.05):
    """y = J x + e with x drawn from N(0, (alpha_g s_j)^2) per group g."""
    rng = np.random.default_rng(seed)
    groups = ["lengths"] * 12 + ["angles"] * 12 + [None] * 2
    base = np.r_[np.full(12, 0.5), np.full(12, 0.002), [5.0, 5.0]]
    jac = rng.normal(0.0, 1.0, (n, 26)) / base * 0.2  # each column moves y by ~0.2 per sigma
    factor = np.array([1.0 if g is None else scales[g] for g in groups])
    x = rng.normal(0.0, 1.0, 26) * base * factor
    y = jac @ x + rng.normal(0.0, noise, n)
    return jac, -y, base, groups  # residual at the prior mean m = 0: r_m = J 0 - y


@pytest.mark.parametrize("truth", [{"lengths": 3.0, "angles": 0.5},
                                   {"lengths": 1.0, "angles": 1.0}])
def test_the_fixed_point_recovers_the_scale_and_the_noise(truth):
    found = []
    for seed in range(8):
        jac, r_m, base, groups = linear_case(truth, seed)
        fit = prior_scale.maximise(jac, r_m, base, groups, 0.2, {})
        found.append([fit.factors["lengths"], fit.factors["angles"], fit.length_sigma_mm])
    median = np.median(np.array(found), axis=0)
    assert median[0] == pytest.approx(truth["lengths"], rel=0.25)
    assert median[1] == pytest.approx(truth["angles"], rel=0.25)
    assert median[2] == pytest.approx(0.05, rel=0.1)


def test_the_optimum_is_the_maximum_of_the_evidence_curve():
    jac, r_m, base, groups = linear_case({"lengths": 2.0, "angles": 1.0}, 3)
    fit = prior_scale.maximise(jac, r_m, base, groups, 0.2, {})
    curve = prior_scale.curve(jac, r_m, base, groups, fit)
    for group, rows in curve.items():
        values = np.array(rows)
        assert fit.log_evidence >= values[:, 1].max() - 1e-6, group
        best = values[np.argmax(values[:, 1]), 0]
        assert best == pytest.approx(fit.factors[group], rel=0.6)  # the grid's nearest point


def test_an_unneeded_group_shrinks_to_the_bound():
    jac, r_m, base, groups = linear_case({"lengths": 1.0, "angles": 1e-6}, 5)
    fit = prior_scale.maximise(jac, r_m, base, groups, 0.2, {})
    assert fit.factors["angles"] < 0.2
    assert prior_scale.SCALE_BOUNDS[0] <= fit.factors["angles"]


def test_groups_of_the_parameters():
    names = ["a2", "theta2", "anchor_x", "compliance_q2", "offset_0"]
    units = ["mm", "deg", "mm", "urad/Nm", "mm"]
    family = [None, None, None, "compliance", None]
    assert prior_scale.groups_of(names, units, family) == ["lengths", "angles", None,
                                                           "compliance", None]
