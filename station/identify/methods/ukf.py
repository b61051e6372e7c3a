r"""`ukf`: the unscented Kalman filter over the parameters (the paper's M3).

State x = the free parameters, identity process model (parameters are constant; a tiny
process noise keeps P positive definite), one cable-length measurement per update:
z_i = L_i, h_i(x) = predicted length of pose i, noise R = sigma_L^2. Prior: x_0 from the
nominal fit, P_0 = diag(prior_sigma^2) (the tolerance prior, `station.identify.prior`);
sigma_L is the MAP problem's cable-length sigma, or MEASUREMENT_SIGMA_MM for a
problem without a prior. Sigma points: Van der Merwe's scaled set
(filterpy's MerweScaledSigmaPoints; Wan & van der Merwe, "The unscented Kalman filter
for nonlinear estimation", 2000). Passes over the poses `passes` times.

`_ParameterUKF` does filterpy's predict and update in closed form for this filter,
with filterpy's weights and sigma points (the unit tests check both against filterpy's
MerweScaledSigmaPoints and UnscentedKalmanFilter; filterpy itself is not imported here
because importing it imports all of scipy.stats, most of a second at the command line):
with an identity process the unscented transform of the sigma points returns x and P
exactly, so predict is P <- P + Q (then fresh sigma points); the update evaluates h for
all sigma points in one vectorised call (filterpy calls h once per point), then, for the
scalar measurement,

    z = sum Wm_i Z_i,  S = sum Wc_i (Z_i - z)^2 + R,  P_xz = sum Wc_i (X_i - x)(Z_i - z),
    K = P_xz / S,      x <- x + K (z_meas - z),       P <- P - S K K^T

(filterpy's UnscentedKalmanFilter.update, with the loops as matrix products).
`_SigmaPoints` builds Van der Merwe's points x, x + U_k, x - U_k (U^T U = (n + lambda) P)
in one step rather than a loop, with lambda = alpha^2 (n + kappa) - n and the weights

    Wm_0 = lambda / (n + lambda),  Wc_0 = Wm_0 + 1 - alpha^2 + beta,
    Wm_i = Wc_i = 1 / (2 (n + lambda))   (i = 1 .. 2n).
"""

from __future__ import annotations

import time

import numpy as np

from station.identify.methods.kalman import PASSES, close, initialise, run_passes
from station.identify.problem import Problem
from station.identify.result import Result

ALPHA, BETA, KAPPA = 0.5, 2.0, 0.0


class _SigmaPoints:
    """Van der Merwe's scaled sigma points and weights (as filterpy's
    MerweScaledSigmaPoints), built without a per-point loop."""

    def __init__(self, n: int, alpha: float, beta: float, kappa: float) -> None:
        self.n, self.alpha, self.beta, self.kappa = n, alpha, beta, kappa
        self.lambda_ = alpha**2 * (n + kappa) - n
        self.Wm = np.full(2 * n + 1, 0.5 / (n + self.lambda_))
        self.Wc = self.Wm.copy()
        self.Wm[0] = self.lambda_ / (n + self.lambda_)
        self.Wc[0] = self.Wm[0] + (1.0 - alpha**2 + beta)

    def sigma_points(self, x: np.ndarray, P: np.ndarray) -> np.ndarray:
        upper = np.linalg.cholesky((self.lambda_ + self.n) * P).T  # rows U_k, U^T U = (n+l) P
        return np.vstack([x, x + upper, x - upper])


class _ParameterUKF:
    """filterpy's UKF for constant parameters: the same maths, without per-point loops."""

    def __init__(self, points: _SigmaPoints) -> None:
        n = points.n
        self.points_fn = points
        self.Wm, self.Wc = points.Wm, points.Wc
        self.x = np.zeros(n)
        self.P = np.eye(n)
        self.Q = np.eye(n)
        self.R = np.eye(1)
        self.sigmas_f = np.zeros((2 * n + 1, n))

    def predict(self) -> None:
        self.P = self.P + self.Q
        self.sigmas_f = self.points_fn.sigma_points(self.x, self.P)

    def update_scalar(self, z: float, predictions: np.ndarray) -> None:
        """The update for one scalar measurement z, given h at every sigma point."""
        z_mean = float(self.Wm @ predictions)
        dz = predictions - z_mean
        s = float(self.Wc @ dz**2) + float(self.R[0, 0])
        k = ((self.Wc * dz) @ (self.sigmas_f - self.x)) / s
        self.x = self.x + k * (z - z_mean)
        self.P = self.P - s * np.outer(k, k)


def estimate(
    problem: Problem,
    x0: np.ndarray,
    *,
    seed: int = 0,
    measurement_sigma_mm: float | None = None,
    passes: int = PASSES,
) -> Result:
    del seed  # deterministic
    start = time.perf_counter()
    n = problem.n_free
    points = _SigmaPoints(n, alpha=ALPHA, beta=BETA, kappa=KAPPA)
    ukf = _ParameterUKF(points)
    initialise(ukf, problem, x0, measurement_sigma_mm)

    def update(pose: int) -> None:
        predictions = problem.pose_prediction_batch(ukf.sigmas_f, pose)
        ukf.update_scalar(float(problem.measured_mm[pose]), predictions)

    history = run_passes(ukf, problem, passes, update)
    residuals = problem.residuals(ukf.x)
    return close(problem, ukf.x.copy(), np.sqrt(np.clip(np.diag(ukf.P), 0, None)), residuals,
                 history, passes, start)
