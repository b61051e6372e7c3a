"""The prior's scale by type-II maximum likelihood: the evidence's optimum recovers the scale
a linear model's parameters were drawn with, it is the evidence's maximum, and it solves
MacKay's stationarity conditions."""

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


def unmodelled_case(seed: int, n: int = 120, noise: float = 0.05):
    """RobotCali's pattern on a linear model: the data carry an error the length
    parameters mimic at 40 times their tolerance, and the angles are barely determined
    (their columns 20 times weaker) and exact. MacKay's fixed point widens the lengths to
    absorb the error and narrows the angles to their bound."""
    jac, _, base, groups = linear_case({"lengths": 1.0, "angles": 1.0}, seed, n=n)
    angles = np.array([g == "angles" for g in groups])
    lengths = np.array([g == "lengths" for g in groups])
    jac = jac.copy()
    jac[:, angles] *= 0.05
    rng = np.random.default_rng(seed + 7)
    missing = jac[:, lengths] @ (40.0 * base[lengths] * rng.normal(0.0, 1.0, lengths.sum()))
    y = missing + rng.normal(0.0, noise, n)
    return jac, -y, base, groups


def test_the_hyperprior_keeps_every_factor_off_its_bounds():
    low, high = prior_scale.SCALE_BOUNDS
    at_bound = 0
    for seed in range(8):
        jac, r_m, base, groups = unmodelled_case(seed)
        free = prior_scale.maximise(jac, r_m, base, groups, 0.2, {})
        at_bound += any(v <= low * 1.0001 or v >= high * 0.9999 for v in free.factors.values())
        held = prior_scale.maximise(jac, r_m, base, groups, 0.2, {},
                                    hyper_log_sigma=np.log(3.0))
        for group, value in held.factors.items():
            assert low * 2 < value < high / 1.5, (seed, group, value)
        # the data still push the lengths beyond 2 hyperprior sigmas: `pushed` says so
        assert "lengths" in held.pushed(), seed
    assert at_bound >= 4, "the case must drive MacKay's factors to a bound, or it tests nothing"


def test_the_optimum_solves_the_stationarity_conditions():
    """At the optimum, sigma_L^2 = |e|^2 / (N - gamma) and each factor's condition
    z2 exp(-2u) - gamma_g - u / tau^2 = 0 hold (module docstring): MacKay's fixed point."""
    tau = np.log(3.0)
    jac, r_m, base, groups = unmodelled_case(2)
    fit = prior_scale.maximise(jac, r_m, base, groups, 0.2, {}, hyper_log_sigma=tau)
    prior = base * np.array([1.0 if g is None else fit.factors[g] for g in groups])
    delta, diag, _, _ = prior_scale._posterior(jac, r_m, prior, fit.length_sigma_mm)
    gamma = 1.0 - diag / prior**2
    e = r_m + jac @ delta
    assert fit.length_sigma_mm**2 == pytest.approx(e @ e / (r_m.size - gamma.sum()), rel=1e-6)
    for g, factor in fit.factors.items():
        k = np.array([h == g for h in groups])
        z2 = float(np.sum((delta[k] / base[k]) ** 2))
        u = np.log(factor)
        assert z2 * np.exp(-2 * u) - gamma[k].sum() - u / tau**2 == pytest.approx(0.0, abs=1e-5)
