"""The discrepancy's evidence over sigma_L, its amplitude and length scale: its value is the
Gaussian marginal likelihood and its gradient and Hessian are the value's derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from station.identify.discrepancy import _KernelEvidence, _squared_distances
from station.model.discrepancy import kernel


def test_value_gradient_and_hessian():
    rng = np.random.default_rng(4)
    joints = rng.uniform(-40.0, 40.0, (50, 6))
    r = 0.2 * np.sin(joints[:, 1] / 8.0) + rng.normal(0.0, 0.05, 50)
    evidence = _KernelEvidence(r, _squared_distances(joints))
    theta = np.array([np.log(0.06), np.log(0.15), np.log(9.0)])
    value, gradient, hessian, fisher = evidence.newton_parts(theta)
    s = (np.exp(2 * theta[0]) * np.eye(50)
         + np.exp(2 * theta[1]) * kernel(joints, joints, np.exp(theta[2])))
    _, logdet = np.linalg.slogdet(s)
    expected = 0.5 * r @ np.linalg.solve(s, r) + 0.5 * logdet + 25.0 * np.log(2.0 * np.pi)
    assert value == pytest.approx(expected, rel=1e-9)
    step = 1e-5
    for i in range(3):
        e = np.zeros(3)
        e[i] = step
        up, down = evidence.newton_parts(theta + e), evidence.newton_parts(theta - e)
        assert gradient[i] == pytest.approx((up[0] - down[0]) / (2 * step), rel=1e-5, abs=1e-6)
        np.testing.assert_allclose(hessian[i], (up[1] - down[1]) / (2 * step), rtol=1e-4,
                                   atol=1e-4)
    assert np.all(np.linalg.eigvalsh(fisher) > -1e-9)
