"""The model discrepancy: a Gaussian process over the joints that decays to the physical
model far from the data, and whose evidence keeps it apart from the parameters."""

from __future__ import annotations

import numpy as np
import pytest

from station.model.discrepancy import Discrepancy, discrepancy_from_json, kernel


def trained(seed: int = 0, n: int = 60) -> Discrepancy:
    rng = np.random.default_rng(seed)
    joints = rng.uniform(-30.0, 30.0, (n, 6))
    residual = 0.3 * np.sin(np.radians(joints[:, 1]) * 12.0) + rng.normal(0.0, 0.02, n)
    return Discrepancy(0.3, 8.0, 0.02, joints, residual)


def test_the_correction_decays_to_zero_far_from_the_data():
    found = trained()
    near = found.predict_mm(found.joints_deg[:5])
    assert np.max(np.abs(near)) > 0.05  # it does correct where it was trained
    far = found.joints_deg[:5] + np.array([90.0, 0, 0, 0, 0, 0])
    assert np.max(np.abs(found.predict_mm(far))) < 1e-6
    # and its sigma grows to the amplitude there: nothing is known of it
    assert found.sigma_mm(far) == pytest.approx(np.full(5, 0.3), rel=1e-6)
    assert np.all(found.sigma_mm(found.joints_deg[:5]) < 0.1)


def test_it_interpolates_the_residual_it_was_trained_on():
    found = trained()
    fitted = found.predict_mm(found.joints_deg)
    # the posterior mean at the data: smoothing, not interpolation (noise 0.02 mm)
    assert np.sqrt(np.mean((fitted - found.residual_mm) ** 2)) < 0.05


def test_the_json_round_trip_predicts_the_same():
    found = trained(3)
    again = discrepancy_from_json(found.to_json())
    probe = found.joints_deg[:7] + 1.5
    assert np.array_equal(again.predict_mm(probe), found.predict_mm(probe))


@pytest.mark.parametrize("broken", [{"kind": "rbf"}, {"amplitude_mm": -1.0},
                                    {"joints_deg": [[0.0] * 6]}])
def test_a_malformed_record_is_refused(broken):
    doc = {**trained().to_json(), **broken}
    with pytest.raises((ValueError, KeyError, TypeError)):
        discrepancy_from_json(doc)


def test_the_kernel_is_the_squared_exponential():
    a = np.zeros((1, 6))
    b = np.array([[3.0, 4.0, 0, 0, 0, 0]])
    assert kernel(a, b, 5.0)[0, 0] == pytest.approx(np.exp(-0.5))
