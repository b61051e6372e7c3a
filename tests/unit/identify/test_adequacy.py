"""The adequacy test: readout resolutions found from the data, chi2 per degree of freedom
against the measurement's noise, and never "adequate" without a noise figure."""

from __future__ import annotations

import numpy as np
import pytest

from station.identify import adequacy


def test_resolution_of_rounded_readouts():
    rng = np.random.default_rng(0)
    assert adequacy.resolution_of(np.round(rng.uniform(-90, 90, 200), 1)) == 0.1
    assert adequacy.resolution_of(np.round(rng.uniform(-90, 90, 200), 2)) == 0.01
    assert adequacy.resolution_of(rng.uniform(-90, 90, 200)) == 0.0


def test_readout_variance_is_the_rounding_error_propagated():
    joints = np.round(np.random.default_rng(1).uniform(-90, 90, (50, 6)), 1)
    jac = np.full((50, 6), 300.0)  # mm per rad
    var, found = adequacy.readout_variance("joints", joints, None, np.full(50, 500.0), jac)
    assert found["joints_deg"] == 0.1
    expected = 6 * 300.0**2 * np.radians(0.1) ** 2 / 12 + 1.0**2 / 12  # lengths: integers
    assert var[0] == pytest.approx(expected)


def test_a_model_that_reaches_the_noise_is_adequate_and_one_that_does_not_is_not():
    rng = np.random.default_rng(2)
    sensor = adequacy.SensorNoise(0.01, "test")
    readout = np.zeros(200)
    ok = adequacy.assess(rng.normal(0, 0.01, 200), 20.0, sensor, None, readout, {})
    assert ok["adequate"] and ok["chi2_per_dof"] == pytest.approx(1.0, abs=0.25)
    assert ok["sensor_sigma_mm"] == pytest.approx(0.01)
    bad = adequacy.assess(rng.normal(0, 0.05, 200), 20.0, sensor, None, readout, {})
    assert not bad["adequate"] and bad["chi2_per_dof"] > 20
    assert "does not explain the data" in bad["message"]
    assert "set-up change" in bad["message"] and "wrong hook" in bad["message"]


def test_the_repeatability_and_the_visits_enter_the_noise():
    rng = np.random.default_rng(3)
    r = rng.normal(0, 0.012, 300)
    sensor = adequacy.SensorNoise(0.01, "test")
    with_rp = adequacy.assess(r, 10.0, sensor, 0.01 * adequacy.RP_PER_SIGMA * 0.66,
                              np.zeros(300), {})
    assert with_rp["pose_noise_mm"] == pytest.approx(np.hypot(0.01, 0.0066))
    visits = adequacy.assess(r, 10.0, sensor, None, np.zeros(300), {}, visits_sigma_mm=0.012,
                             n_visits=adequacy.MIN_VISITS)
    assert visits["pose_noise_mm"] == pytest.approx(0.012) and "reference visits" in \
        visits["noise_source"]


def test_without_a_noise_figure_it_says_so_and_never_adequate():
    doc = adequacy.assess(np.zeros(50) + 0.001, 5.0, adequacy.SensorNoise(), None,
                          np.zeros(50), {})
    assert doc["adequate"] is False and doc["chi2_per_dof"] is None
    assert doc["sensor_sigma_mm"] is None
    assert doc["message"].startswith("sensor noise not known")
