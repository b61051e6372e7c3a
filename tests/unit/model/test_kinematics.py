"""Forward kinematics and the analytic Jacobian of the cable-length models."""

from __future__ import annotations

import numpy as np
import pytest

from station.model.data import read_csv
from station.model.kinematics import Geometry, forward_position_mm
from station.model.measurement import CableModel
from station.model.parameters import N_PARAMETERS, ParameterLayout
from station.robots import load_robot

LAYOUT = ParameterLayout.for_robot(load_robot("irb120"))


def test_nominal_model_reproduces_controller_positions(robotcali_csv):
    data = read_csv(robotcali_csv)
    position = forward_position_mm(np.radians(data.joints_deg), Geometry.nominal(LAYOUT.robot))
    error = position - data.cartesian_mm
    # Joint angles are rounded to 0.1 deg in the file: ~0.3 mm RMS, under 0.6 mm max.
    assert np.sqrt(np.mean(error**2)) < 0.3
    assert np.abs(error).max() < 0.6


def test_home_pose_matches_the_product_specification():
    # IRB 120 at q = 0: the flange is at x = 302 + 72 = 374 mm, z = 290 + 270 + 70 = 630 mm.
    position = forward_position_mm(np.zeros((1, 6)), Geometry.nominal(LAYOUT.robot))
    np.testing.assert_allclose(position[0], [374.0, 0.0, 630.0], atol=1e-9)


@pytest.mark.parametrize("kind", ["joints", "cartesian"])
def test_analytic_jacobian_matches_finite_differences(robotcali_csv, kind):
    data = read_csv(robotcali_csv)
    model = CableModel(LAYOUT, data, kind)
    rng = np.random.default_rng(7)
    values = rng.normal(0, 0.01, N_PARAMETERS)
    values[24:27] = [600.0, -400.0, 100.0]
    values[27:30] = [1.0, 2.0, 30.0]
    predicted, jac = model.predict_and_jacobian(values)
    np.testing.assert_allclose(predicted, model.predict(values))
    step = 1e-6
    for k in range(N_PARAMETERS):
        delta = np.zeros(N_PARAMETERS)
        delta[k] = step
        numeric = (model.predict(values + delta) - model.predict(values - delta)) / (2 * step)
        np.testing.assert_allclose(jac[:, k], numeric, atol=1e-5, err_msg=LAYOUT.names[k])


def test_batch_prediction_matches_single(robotcali_csv):
    data = read_csv(robotcali_csv)
    model = CableModel(LAYOUT, data, "joints")
    rng = np.random.default_rng(3)
    value_sets = rng.normal(0, 0.01, (5, N_PARAMETERS))
    value_sets[:, 24:27] = [600.0, -400.0, 100.0]
    batch = model.predict_batch(value_sets, pose=11)
    single = [model.predict(v)[11] for v in value_sets]
    np.testing.assert_allclose(batch, single, rtol=1e-12)


def test_hayati_link_uses_beta_not_d():
    assert "beta2" in LAYOUT.names and "d2" not in LAYOUT.names
    assert LAYOUT.units[LAYOUT.names.index("beta2")] == "deg"
