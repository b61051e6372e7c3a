"""The evidence over sigma_L and the group factors, in the parameters' space: its value is
`prior_scale.log_evidence`'s and its gradient and Hessian are the value's derivatives."""

from __future__ import annotations

import numpy as np
import pytest

from station.identify import prior_scale
from station.identify.linear_evidence import LinearEvidence
from tests.unit.identify.test_prior_scale import linear_case


@pytest.mark.parametrize("tau", [None, np.log(3.0)])
def test_value_gradient_and_hessian(tau):
    jac, r_m, base, groups = linear_case({"lengths": 3.0, "angles": 0.5}, 1, n=60)
    evidence = LinearEvidence(jac, r_m, base, groups, tau)
    theta = np.array([np.log(0.07), 0.6, -0.4])  # ln sigma_L, ln alpha (angles, lengths)
    value, gradient, hessian, fisher = evidence.newton_parts(theta)
    prior = evidence.prior(theta)
    assert evidence.log_evidence(theta, value) == pytest.approx(
        prior_scale.log_evidence(jac, r_m, prior, np.exp(theta[0])), rel=1e-10)
    step = 1e-5
    for i in range(theta.size):
        e = np.zeros(theta.size)
        e[i] = step
        up, down = evidence.newton_parts(theta + e), evidence.newton_parts(theta - e)
        assert gradient[i] == pytest.approx((up[0] - down[0]) / (2 * step), rel=1e-5, abs=1e-6)
        np.testing.assert_allclose(hessian[i], (up[1] - down[1]) / (2 * step), rtol=1e-4,
                                   atol=1e-4)
    assert np.all(np.linalg.eigvalsh(fisher) > -1e-9)  # the fallback curvature is PSD
