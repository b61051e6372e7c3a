r"""The tolerance prior of MAP identification and the gauge convention.

MAP estimation (`--prior tolerance`) minimises

    sum_i (r_i / sigma_L)^2 + sum_j ((x_j - m_j) / sigma_j)^2

over the free parameters x: r the cable-length residuals, sigma_L the length noise,
m the prior mean and sigma_j each parameter's 1-sigma tolerance (Tarantola, "Inverse
Problem Theory", 2005, ch. 3: a Gaussian prior turns least squares into a
Tikhonov-regularised problem). The prior:

  - kinematic deviations: mean 0 (nominal), sigma from the robot file's `[tolerances]`
    (length_mm for a_i and d_i, twist_deg for alpha_i, joint_zero_deg for theta_i,
    hayati_beta_deg for beta_i);
  - hook: mean the configured hook, sigma the cell's hook sigma;
  - anchor and cable zero: mean the "before" fit (nominal kinematics; the data determine
    them far better than a tape measure), sigma the cell's anchor and cable-zero sigmas.

The same sigmas are the UKF's initial covariance, so UKF + SLM is one Bayesian estimate.

A prior makes every parameter estimable, but six directions of the cable model are
exact symmetries (gauge freedoms), which no data and no prior should decide:
  - theta1 with the anchor rotated about axis 1, and d1 with the anchor shifted along it
    (base and anchor move together: one cable cannot see it);
  - a6, d6, alpha6, theta6 with the hook: link 6's frame and the hook offset only enter
    as one point on the flange.
They are fixed by convention: the base frame is the one joint 1 defines, and link 6 is
nominal with the hook carrying its offsets (GAUGE_FIXED). tests/unit/identify/test_prior.py
checks that these are exactly the null space of the Jacobian on wide poses.
"""

from __future__ import annotations

import numpy as np

from station.errors import StationError
from station.identify.settings import GeometrySigma
from station.model.held import Held, HoldCause
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout

GAUGE_FIXED = ("theta1", "d1", "a6", "d6", "alpha6", "theta6")
GAUGE_REASON = {
    "theta1": "fixed by convention: exactly traded with a rotation of the anchor about axis 1",
    "d1": "fixed by convention: exactly traded with a shift of the anchor along axis 1",
    **{
        name: "fixed by convention: link 6's offsets and the hook offset trade exactly "
        "(the hook carries them)"
        for name in ("a6", "d6", "alpha6", "theta6")
    },
}
# what each trades with: the anchor, or the hook offset
GAUGE_PARTNERS = {"theta1": ("anchor",), "d1": ("anchor",),
                  **{name: ("hook",) for name in ("a6", "d6", "alpha6", "theta6")}}


def gauge_held(name: str) -> Held:
    """Why the gauge-fixed parameter `name` is held (the MAP fit)."""
    return Held(HoldCause.CONVENTION, GAUGE_PARTNERS[name], GAUGE_REASON[name])
PRIORS = ("tolerance", "none")

# A parameter is determined by the "data" when its posterior sigma is below
# DATA_RATIO x its prior sigma, by the "prior" when above PRIOR_RATIO x, else "partly".
DATA_RATIO = 0.5
PRIOR_RATIO = 0.9


def tolerance_sigma(layout: ParameterLayout, geometry: GeometrySigma) -> np.ndarray:
    """Each parameter's prior 1-sigma (31,), internal units (mm, rad)."""
    tolerances = layout.robot.tolerances
    if tolerances is None:
        raise StationError(
            f"robot {layout.robot.key!r} has no [tolerances] section: add one, or use --prior none"
        )
    sigma = np.empty(N_PARAMETERS)
    for i in range(6):
        second = tolerances.hayati_beta_deg if i in layout.robot.hayati_links else None
        sigma[4 * i : 4 * i + 4] = [
            tolerances.length_mm,
            tolerances.length_mm if second is None else np.radians(second),
            np.radians(tolerances.twist_deg),
            np.radians(tolerances.joint_zero_deg),
        ]
    sigma[ANCHOR] = geometry.anchor_mm
    sigma[HOOK] = geometry.hook_mm
    sigma[CABLE_ZERO] = geometry.cable_zero_mm
    if not np.all(sigma > 0):
        raise StationError("prior sigmas must be > 0 (check [tolerances] and [geometry])")
    return sigma


def gauge_fixed(layout: ParameterLayout) -> np.ndarray:
    """Indices of the parameters fixed by the gauge convention (see the module doc)."""
    return np.array([layout.names.index(name) for name in GAUGE_FIXED], int)


def determined(prior_sigma: float, posterior_sigma: float) -> str:
    """"data", "partly" or "prior": how much the poses narrowed a parameter down."""
    if not np.isfinite(posterior_sigma) or posterior_sigma > PRIOR_RATIO * prior_sigma:
        return "prior"
    return "data" if posterior_sigma < DATA_RATIO * prior_sigma else "partly"
