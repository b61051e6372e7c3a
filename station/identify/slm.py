r"""`slm`: the paper's variable step-size Levenberg-Marquardt (Li, Li & Luo, eq. 10).

Each iteration computes the LM step on column-scaled parameters (D = column norms of J),

    v = -(Js^T Js + lambda I)^-1 Js^T r,     Js = J D^-1

(normal equations, one Cholesky factorisation per iteration) and moves
x_{t+1} = x_t + delta_t D^-1 v with the step scale delta_{t+1} = mu delta_t, capped at 1
(plain LM). The damping lambda follows the gain ratio rho = actual / predicted decrease
(Nielsen, "Damping parameter in Marquardt's method", IMM-REP-1999-05): a step with
rho > 0 is accepted and lambda *= max(1/3, 1 - (2 rho - 1)^3); otherwise it is rejected
and lambda grows by nu (doubling each time). The short first steps keep the early
iterations from jumping along poorly determined directions.

The station adds geodesic acceleration (Transtrum & Sethna, "Improvements to the
Levenberg-Marquardt algorithm for nonlinear least-squares minimization", 2012): the
second directional derivative r_vv of the residuals along the LM velocity v is estimated
by one extra residual evaluation, the acceleration a solves the same damped system with
Js^T r_vv, and the step is v + a/2 when |a| <= ALPHA_GEODESIC |v|. Calibration problems
with a weakly exciting pose set are "sloppy" (long curved valleys of near-equal cost),
where this cuts the iterations several-fold; it does not change the minimiser.

Stopping: the scaled gradient, the step or the relative cost decrease of one step below
TOLERANCE (a converged fit), or the fit has stalled: over the last STALL_WINDOW accepted
steps the RMSE fell by less than STALL_RTOL of itself. In a sloppy valley the cost keeps
falling by tiny amounts for hundreds of iterations while the parameters drift along
directions the poses do not determine; on the RobotCali poses the last ~130 of ~210
iterations of the joints fit lower the RMSE by 2 um of 226 um. STALL_RTOL = 1e-3 (0.2 um
there per 10 steps) is far below the data's resolution (RobotCali's lengths are given to
0.01 mm). A damped system that rounding makes indefinite is damped more, as a rejected
step would be.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.linalg import lapack

from station.identify.problem import Problem
from station.identify.result import Result

DELTA_0 = 0.5
MU = 1.5
LAMBDA_0 = 1e-3
MAX_ITERATIONS = 200
TOLERANCE = 1e-10
ALPHA_GEODESIC = 0.75
GEODESIC_PROBE = 0.1
STALL_WINDOW = 10
STALL_RTOL = 1e-3


def _damped_factor(js: np.ndarray, lam: float) -> np.ndarray | None:
    """Cholesky factor of Js^T Js + lambda I (LAPACK dpotrf), None if not positive definite."""
    normal = js.T @ js
    normal.flat[:: normal.shape[0] + 1] += lam
    factor, info = lapack.dpotrf(normal, lower=0, clean=0)
    return factor if info == 0 else None


def _solve(factor: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """(Js^T Js + lambda I)^-1 rhs from its Cholesky factor (LAPACK dpotrs)."""
    return lapack.dpotrs(factor, rhs, lower=0)[0]


def _stalled(history: list[float]) -> bool:
    """True when the last STALL_WINDOW accepted steps lowered the RMSE by < STALL_RTOL."""
    if len(history) <= STALL_WINDOW:
        return False
    return history[-1 - STALL_WINDOW] - history[-1] < STALL_RTOL * history[-1]


def estimate(
    problem: Problem,
    x0: np.ndarray,
    *,
    seed: int = 0,
    delta_0: float = DELTA_0,
    mu: float = MU,
    max_iterations: int = MAX_ITERATIONS,
    geodesic: bool = True,
) -> Result:
    del seed  # deterministic
    start = time.perf_counter()
    x = np.array(x0, float)
    r, jac = problem.residuals_and_jacobian(x)
    cost = float(r @ r)
    lam, nu, delta = LAMBDA_0, 2.0, delta_0
    history = [float(np.sqrt(cost / r.size))]
    status, message = "max_iterations", f"stopped after {max_iterations} iterations"
    iteration = 0
    for iteration in range(1, max_iterations + 1):
        scale = np.sqrt(np.einsum("ij,ij->j", jac, jac))
        scale[scale == 0] = 1.0
        js = jac / scale
        gradient = js.T @ r
        if np.max(np.abs(gradient)) <= TOLERANCE * max(cost, 1e-300) ** 0.5 * 1e3:
            status, message = (
                "converged",
                f"gradient below tolerance after {iteration - 1} iterations",
            )
            break
        factor = _damped_factor(js, lam)
        if factor is None:  # rounding made the damped system indefinite: damp more
            lam, nu = lam * nu, nu * 2.0
            continue
        velocity = -_solve(factor, gradient)
        step = velocity
        along = js @ velocity  # first-order change of r along the velocity
        if geodesic:
            r_probe = problem.residuals(x + GEODESIC_PROBE * velocity / scale)
            r_vv = 2.0 / GEODESIC_PROBE * ((r_probe - r) / GEODESIC_PROBE - along)
            acceleration = -_solve(factor, js.T @ r_vv)
            if np.linalg.norm(acceleration) <= ALPHA_GEODESIC * np.linalg.norm(velocity):
                step = velocity + 0.5 * acceleration
        step = delta * step
        predicted = cost - float(np.sum((r + delta * along) ** 2))
        candidate = x + step / scale
        # Most steps are accepted, so the Jacobian comes with the candidate's residuals.
        r_new, jac_new = problem.residuals_and_jacobian(candidate)
        cost_new = float(r_new @ r_new)
        rho = (cost - cost_new) / predicted if predicted > 0 else -1.0
        delta = min(1.0, mu * delta)
        if rho > 0:
            small_gain = (cost - cost_new) <= TOLERANCE * cost
            small_step = np.linalg.norm(step) <= 1e-10 * (1.0 + np.linalg.norm(x * scale))
            x, r, jac, cost = candidate, r_new, jac_new, cost_new
            lam *= max(1.0 / 3.0, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = 2.0
            history.append(float(np.sqrt(cost / r.size)))
            if small_gain or small_step:
                status, message = "converged", f"converged after {iteration} iterations"
                break
            if _stalled(history):
                status, message = (
                    "converged",
                    f"stalled after {iteration} iterations: RMSE down < {STALL_RTOL:.1%} "
                    f"over {STALL_WINDOW} steps",
                )
                break
        else:
            lam *= nu
            nu *= 2.0
            if lam > 1e16:
                status, message = "converged", f"no further decrease after {iteration} iterations"
                break
    return Result(
        x=x,
        sigma=problem.sigma(x),
        residuals_mm=r,
        history=history,
        elapsed_s=time.perf_counter() - start,
        status=status,
        message=message,
        n_iterations=iteration,
    )
