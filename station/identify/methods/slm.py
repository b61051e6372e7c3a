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

The cost is the sum of squares of the problem's objective f (the cable residuals, or
the augmented MAP vector with a prior: `Problem.objective`); the history reports the
cable-length RMSE.

Stopping (TERMINATIONS, in the manner of scipy's least_squares status): the scaled
gradient below GRADIENT_TOLERANCE x |f|, the relative cost decrease of one step below
COST_TOLERANCE, the step below STEP_TOLERANCE (relative), or the fit has stalled: over
the last STALL_WINDOW accepted steps the objective's RMS fell by less than STALL_RTOL of
itself. Those four count as converged; a damping overflow (lambda above LAMBDA_MAX: no
step lowers the cost) and the iteration limit do not. In a sloppy valley the cost keeps
falling by tiny amounts for hundreds of iterations while the parameters drift along
directions the poses do not determine; on the RobotCali poses the last ~130 of ~210
iterations of the unregularised joints fit lower the RMSE by 2 um of 226 um.
STALL_RTOL = 1e-3 (0.2 um there per 10 steps) is far below the data's resolution
(RobotCali's lengths are given to 0.01 mm). A damped system that rounding makes
indefinite is damped more, as a rejected step would be.

From a nearby fit's answer (`estimate_warm`: a refit at another sigma_L, prior scale or
set of weights, a model with one more term family, a CV fold), the first step is the
full one and the damping starts at WARM_LAMBDA_0, the choice of Madsen, Nielsen &
Tingleff ("Methods for non-linear least squares problems", IMM 2004, sec. 3.2: tau =
1e-6 of the largest diagonal of J^T J, here the unit-scaled columns', when x0 is believed
close to the minimiser), without the geodesic acceleration. The short, damped first
steps and the acceleration are for a start far from it, along a curved valley; from one
near it they only take iterations (about half of them on RobotCali's poses) and the
acceleration's extra residual evaluation per step (the steps are as many without it).
The stopping rules, and so the minimiser to within them, are the same.
"""

from __future__ import annotations

import time

import numpy as np

from station.identify.problem import Problem
from station.identify.result import Result

DELTA_0 = 0.5  # first step scale
MU = 1.5  # step scale growth per iteration, capped at 1
LAMBDA_0 = 1e-3  # initial damping
WARM_DELTA_0 = 1.0  # from a nearby fit's answer (`estimate_warm`): the full step at once
WARM_LAMBDA_0 = 1e-6  # and little damping
NU_0 = 2.0  # damping growth after a rejected step (doubles with each further rejection)
LAMBDA_SHRINK_MIN = 1.0 / 3.0  # Nielsen's floor on the damping decrease factor
LAMBDA_MAX = 1e16  # damping overflow: no step lowers the cost
MAX_ITERATIONS = 200
GRADIENT_TOLERANCE = 1e-7  # max |Js^T f| relative to |f|
COST_TOLERANCE = 1e-10  # relative cost decrease of one accepted step
STEP_TOLERANCE = 1e-10  # |step| relative to 1 + |D x|
ALPHA_GEODESIC = 0.75  # accept the geodesic correction when |a| <= this x |v|
GEODESIC_PROBE = 0.1  # finite-difference step along v for r_vv
STALL_WINDOW = 10
STALL_RTOL = 1e-3

# termination -> (counts as converged, what it means)
TERMINATIONS: dict[str, tuple[bool, str]] = {
    "gradient": (True, "gradient below tolerance"),
    "cost": (True, "relative cost decrease below tolerance"),
    "step": (True, "step below tolerance"),
    "stall": (True, f"stalled: RMS down < {STALL_RTOL:.1%} over {STALL_WINDOW} steps"),
    "damping": (False, "damping overflow: no step lowers the cost"),
    "max_iterations": (False, "iteration limit reached"),
}


def _damped_factor(js: np.ndarray, lam: float) -> np.ndarray | None:
    """Lower Cholesky factor L of Js^T Js + lambda I (LAPACK potrf through numpy: scipy.linalg
    would cost its import at the command line), None if not positive definite."""
    normal = js.T @ js
    normal.flat[:: normal.shape[0] + 1] += lam
    try:
        return np.linalg.cholesky(normal)
    except np.linalg.LinAlgError:
        return None


def _solve(factor: np.ndarray, rhs: np.ndarray) -> np.ndarray:
    """(Js^T Js + lambda I)^-1 rhs = L^-T L^-1 rhs from its Cholesky factor L."""
    return np.linalg.solve(factor.T, np.linalg.solve(factor, rhs))


def _stalled(history: list[float]) -> bool:
    """True when the last STALL_WINDOW accepted steps lowered the RMS by < STALL_RTOL."""
    if len(history) <= STALL_WINDOW:
        return False
    return history[-1 - STALL_WINDOW] - history[-1] < STALL_RTOL * history[-1]


def estimate(
    problem: Problem,
    x0: np.ndarray,
    *,
    seed: int = 0,
    delta_0: float = DELTA_0,
    lambda_0: float = LAMBDA_0,
    mu: float = MU,
    max_iterations: int = MAX_ITERATIONS,
    geodesic: bool = True,
) -> Result:
    del seed  # deterministic
    start = time.perf_counter()
    x = np.array(x0, float)
    f, jac = problem.objective_and_jacobian(x)
    cost = float(f @ f)
    lam, nu, delta = lambda_0, NU_0, delta_0
    history = [_rmse(problem.residuals_of(f))]
    rms = [float(np.sqrt(cost / f.size))]  # of the objective: what the stall rule watches
    termination = "max_iterations"
    iteration = 0
    while iteration < max_iterations:
        iteration += 1
        scale = np.sqrt(np.einsum("ij,ij->j", jac, jac))
        scale[scale == 0] = 1.0
        js = jac / scale
        gradient = js.T @ f
        if np.max(np.abs(gradient)) <= GRADIENT_TOLERANCE * max(cost, 1e-300) ** 0.5:
            termination = "gradient"
            break
        factor = _damped_factor(js, lam)
        if factor is None:  # rounding made the damped system indefinite: damp more
            lam, nu = lam * nu, nu * 2.0
            continue
        step, along = _lm_step(problem, x, f, js, scale, factor, gradient, geodesic)
        step = delta * step
        predicted = cost - float(np.sum((f + delta * along) ** 2))
        candidate = x + step / scale
        # Most steps are accepted, so the Jacobian comes with the candidate's objective.
        f_new, jac_new = problem.objective_and_jacobian(candidate)
        cost_new = float(f_new @ f_new)
        rho = (cost - cost_new) / predicted if predicted > 0 else -1.0
        delta = min(1.0, mu * delta)
        if rho > 0:
            small_gain = (cost - cost_new) <= COST_TOLERANCE * cost
            small_step = np.linalg.norm(step) <= STEP_TOLERANCE * (1.0 + np.linalg.norm(x * scale))
            x, f, jac, cost = candidate, f_new, jac_new, cost_new
            lam *= max(LAMBDA_SHRINK_MIN, 1.0 - (2.0 * rho - 1.0) ** 3)
            nu = NU_0
            history.append(_rmse(problem.residuals_of(f)))
            rms.append(float(np.sqrt(cost / f.size)))
            if small_gain or small_step:
                termination = "cost" if small_gain else "step"
                break
            if _stalled(rms):
                termination = "stall"
                break
        else:
            lam *= nu
            nu *= 2.0
            if lam > LAMBDA_MAX:
                termination = "damping"
                break
    return _result(problem, x, f, history, start, termination, iteration)


def estimate_warm(problem: Problem, x0: np.ndarray, *, seed: int = 0) -> Result:
    """`estimate` from a nearby fit's answer x0 (module docstring)."""
    return estimate(problem, x0, seed=seed, delta_0=WARM_DELTA_0, lambda_0=WARM_LAMBDA_0,
                    geodesic=False)


def _lm_step(problem: Problem, x: np.ndarray, f: np.ndarray, js: np.ndarray, scale: np.ndarray,
             factor: np.ndarray, gradient: np.ndarray,
             geodesic: bool) -> tuple[np.ndarray, np.ndarray]:
    """The damped Gauss-Newton step in scaled coordinates (the velocity), with the
    geodesic acceleration added when it is small enough, and the first-order change of f
    along the velocity (the predicted gain's)."""
    velocity = -_solve(factor, gradient)
    along = js @ velocity
    if not geodesic:
        return velocity, along
    f_probe = problem.objective(x + GEODESIC_PROBE * velocity / scale)
    f_vv = 2.0 / GEODESIC_PROBE * ((f_probe - f) / GEODESIC_PROBE - along)
    acceleration = -_solve(factor, js.T @ f_vv)
    if np.linalg.norm(acceleration) <= ALPHA_GEODESIC * np.linalg.norm(velocity):
        return velocity + 0.5 * acceleration, along
    return velocity, along


def _result(problem: Problem, x: np.ndarray, f: np.ndarray, history: list[float],
            start: float, termination: str, iteration: int) -> Result:
    converged, meaning = TERMINATIONS[termination]
    # The gradient is checked before the step of an iteration is taken.
    steps = iteration - 1 if termination == "gradient" else iteration
    if converged:
        status = "converged"
    else:
        status = "max_iterations" if termination == "max_iterations" else "failed"
    return Result(
        x=x,
        sigma=problem.sigma(x),
        residuals_mm=problem.residuals_of(f),
        history=history,
        elapsed_s=time.perf_counter() - start,
        status=status,
        message=f"{meaning} after {steps} iterations",
        n_iterations=iteration,
        termination=termination,
    )


def _rmse(residuals_mm: np.ndarray) -> float:
    return float(np.sqrt(np.mean(residuals_mm**2)))
