"""The cable-length sigma of the robust fit comes from the inliers at the robust scale:
a 30 % share of outliers does not inflate it (a plain RMS would be many times the noise)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.config.cell import FIXTURES_DIR, load_config
from station.identify import robust
from station.identify.calibrate import Settings, calibrate
from station.identify.prior import GeometrySigma
from station.model.data import PoseData
from station.plan.design import candidate_pool
from station.sim.cell import quantize
from station.sim.truth import make_truth

NOISE_MM = 0.0045


def outlier_set(n: int, share: float, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    r = rng.normal(0.0, 0.02, n)
    bad = rng.choice(n, int(share * n), replace=False)
    r[bad] += rng.uniform(0.5, 5.0, bad.size) * rng.choice([-1.0, 1.0], bad.size)
    return r, bad


def test_the_inlier_sigma_ignores_a_30_percent_share_of_outliers():
    for seed in range(5):
        r, _ = outlier_set(300, 0.3, seed)
        scale = robust.mad_scale(r)
        assert robust.inlier_sigma(r, scale) == pytest.approx(0.02, rel=0.15)
        assert np.sqrt(np.mean(r**2)) > 20 * 0.02  # what an RMS of every pose gives


def test_the_fit_of_a_session_with_30_percent_outliers_weighs_its_data_by_the_noise():
    config = load_config(FIXTURES_DIR / "cells" / "sim.toml")
    g = config.geometry
    truth = make_truth(4, g.anchor_mm, g.hook_mm, g.cable_zero_mm, config.robot)
    n = 120
    q = candidate_pool(config.plan_settings(n=n, seed=4), n, np.random.default_rng(4))
    rng = np.random.default_rng(5)
    length = truth.length_mm(q) + rng.normal(0.0, NOISE_MM, n)
    bad = rng.choice(n, int(0.3 * n), replace=False)
    length[bad] += rng.uniform(0.5, 3.0, bad.size) * rng.choice([-1.0, 1.0], bad.size)
    data = PoseData(quantize(q, 0.01), length, quantize(truth.controller_flange_mm(q), 0.01))
    settings = Settings(model="cartesian", cv_folds=0, terms=(), hook_mm=g.hook_mm,
                        geometry_sigma=GeometrySigma.from_geometry(g))
    cal = calibrate(data, settings)
    assert set(bad.tolist()) <= set(cal.outliers)
    assert len(cal.outliers) <= bad.size + 3
    floor = np.hypot(NOISE_MM, 0.01 / np.sqrt(12) * 1.3)  # the noise and the flange rounding
    assert cal.report.prior["length_sigma_mm"] == pytest.approx(floor, rel=0.35)
    assert cal.report.robust["scale_mm"] < 3 * floor
    clean = calibrate(dataclasses.replace(data, length_mm=truth.length_mm(q)
                                          + rng.normal(0.0, NOISE_MM, n)), settings)
    assert cal.metrics["after"]["rmse_mm"] == pytest.approx(clean.metrics["after"]["rmse_mm"],
                                                            rel=0.3)
