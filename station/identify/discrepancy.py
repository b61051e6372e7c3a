r"""Fitting the model discrepancy (`station.model.discrepancy`) with the physical model.

With a discrepancy the cable lengths' covariance is C = sigma_L^2 I + s^2 K (K the
kernel over the poses' joints, length scale l), without one sigma_L^2 I. Linearised at the
MAP estimate x_hat, r(m + d) ~ r_m + J d with d ~ N(0, P^2) (P the prior sigmas, each
group g scaled by alpha_g), the lengths' marginal is r_m ~ N(0, S), S = C + J P^2 J^T, and

    ln E = -1/2 r_m^T S^-1 r_m - 1/2 ln |S| - N/2 ln 2 pi

(Rasmussen & Williams 2006, eq. 5.8, with the physical parameters integrated out as a
linear model's; O'Hagan 1978). Hyperparameters maximise ln E + sum_g ln N(ln alpha_g; 0,
tau^2), the groups' log-normal hyperprior (`prior_scale`), by projected Newton on their
logarithms (`bounded_newton`) with the analytic gradient d ln E / d theta = 1/2 tr((a a^T
- S^-1) dS/d theta), a = S^-1 r_m (ibid. eq. 5.9), and its Hessian, in two steps
(`station.identify.candidates` says why): the physical fit's sigma_L and alpha_g without
a discrepancy (`choose_hyper`, in the parameters' space: `linear_evidence`), then s, l
and sigma_L on that fit's residuals with no parameter left (`discrepancy_hyper`, from two
starts of l).
The discrepancy is kept only when it raises that optimum by more than GAIN_THRESHOLD
over the best without it (the threshold the term families use).

A calibration adds the discrepancy inside its envelope only (`model.envelope`): beyond the
poses it was conditioned on, a Gaussian process extrapolates its last trend, which on
RobotCali's real poses made the held-out tails of joint 3 worse than nominal.

Given them, the physical parameters are the generalised least-squares MAP estimate,

    x = argmin r(x)^T C^-1 r(x) + |(x - m) / p|^2,

solved by Gauss-Newton on the whitened rows (Cholesky of C), step-halved; the same on
a subset of the rows gives the cross-validation folds, whose held-out poses are then
predicted by the physical model plus the discrepancy conditioned on the training rows.
Region-out folds hold out the tails of one joint's range (`region_folds`): extrapolation.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.identify import bounded_newton
from station.identify.linear_evidence import LinearEvidence
from station.identify.problem import Problem
from station.model.discrepancy import Discrepancy, kernel
from station.model.envelope import Envelope

GAIN_THRESHOLD = 3.0  # ln E gain the discrepancy must bring, as a term family must
MAX_POSES = 2000  # C is N x N: above this (a flight's readings) no discrepancy is fitted
SIGMA_BOUNDS_MM = (1e-3, 10.0)
AMPLITUDE_BOUNDS_MM = (1e-4, 50.0)
LENGTH_SCALE_BOUNDS_DEG = (2.0, 15.0)  # shorter than the kinematics' own variation (module doc)
FACTOR_BOUNDS = (0.05, 100.0)
LENGTH_SCALE_STARTS_DEG = (5.0, 12.0)
REFIT_ITERATIONS = 30
REFIT_RTOL = 1e-10
REGION_TAIL = 0.1  # region-out folds: each joint's lower and upper 10 % held out
REGION_JOINTS = (0, 1, 2)


@dataclass(frozen=True)
class Hyper:
    """The hyperparameters the evidence chose (module docstring); amplitude_mm 0: none."""

    factors: dict[str, float]
    length_sigma_mm: float
    amplitude_mm: float
    length_scale_deg: float
    log_evidence: float  # ln E at the optimum (without the hyperprior)
    log_evidence_gain: float  # the optimum's rise over the best without the discrepancy

    @property
    def has_discrepancy(self) -> bool:
        return self.amplitude_mm > 0.0


def _squared_distances(joints_deg: np.ndarray) -> np.ndarray:
    q = np.asarray(joints_deg, float)
    d2 = np.sum(q**2, 1)[:, None] + np.sum(q**2, 1)[None, :] - 2.0 * q @ q.T
    return np.clip(d2, 0.0, None)


class _KernelEvidence:
    """-ln E of residuals r with no parameters left, S = sigma_L^2 I + s^2 K, over theta =
    [ln sigma_L, ln s, ln l], with its gradient, Hessian and Fisher information
    (`bounded_newton`). The derivatives of S are D_sigma = 2 sigma_L^2 I, D_s = 2 s^2 K =
    2 (S - sigma_L^2 I) and D_l = s^2 K . d2 / l^2, so S^-1 D_s = 2 (I - sigma_L^2 S^-1)
    needs no product: one evaluation is a Cholesky, an inverse and one N x N product."""

    def __init__(self, r: np.ndarray, d2: np.ndarray) -> None:
        self.r, self.d2 = np.asarray(r, float), d2
        self.half_d2 = -0.5 * d2

    def log_evidence(self, theta: np.ndarray, value: float) -> float:
        """ln E at theta, given f there (no hyperprior: -f)."""
        return -value

    def newton_parts(self, theta: np.ndarray
                     ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        n = self.r.size
        sigma2, amp2 = np.exp(2.0 * theta[0]), np.exp(2.0 * theta[1])
        ell2 = np.exp(2.0 * theta[2])
        k = np.exp(self.half_d2 / ell2)
        s = amp2 * k
        s.flat[:: n + 1] += sigma2
        try:
            chol = np.linalg.cholesky(s)
        except np.linalg.LinAlgError:
            return np.inf, np.zeros(3), np.eye(3), np.eye(3)
        inverse = np.linalg.inv(s)  # (numpy's inverse of the triangular factor is slower)
        inverse = 0.5 * (inverse + inverse.T)
        a = inverse @ self.r
        log_e = (-0.5 * float(self.r @ a) - float(np.sum(np.log(np.diag(chol))))
                 - 0.5 * n * np.log(2.0 * np.pi))
        d_ell = amp2 * k * (self.d2 / ell2)  # D_l
        w_ell = inverse @ d_ell  # S^-1 D_l
        trace_inv, trace_inv2 = float(np.trace(inverse)), float(np.sum(inverse * inverse))
        s_inv_a = inverse @ a
        aa = float(a @ a)
        # the gradient of ln E, 1/2 tr(q D_i) = 1/2 (a^T D_i a - tr(S^-1 D_i))
        d_ell_a = d_ell @ a
        grad = np.array([sigma2 * (aa - trace_inv),
                         float(self.r @ a) - sigma2 * aa - (n - sigma2 * trace_inv),
                         0.5 * (float(a @ d_ell_a) - float(np.trace(w_ell)))])
        # D_i a, S^-1 D_i a and the Fisher information 1/2 tr(S^-1 D_i S^-1 D_j)
        b = [2.0 * sigma2 * a, 2.0 * (self.r - sigma2 * a), d_ell_a]
        c = [2.0 * sigma2 * s_inv_a, 2.0 * (a - sigma2 * s_inv_a), w_ell @ a]
        trace_w_ell = float(np.trace(w_ell))
        inv_w_ell = float(np.sum(inverse * w_ell.T))  # tr(S^-1 S^-1 D_l)
        fisher = 0.5 * np.array([
            [4.0 * sigma2**2 * trace_inv2,
             4.0 * sigma2 * (trace_inv - sigma2 * trace_inv2),
             2.0 * sigma2 * inv_w_ell],
            [0.0, 4.0 * (n - 2.0 * sigma2 * trace_inv + sigma2**2 * trace_inv2),
             2.0 * (trace_w_ell - sigma2 * inv_w_ell)],
            [0.0, 0.0, float(np.sum(w_ell * w_ell.T))]])
        fisher = np.triu(fisher) + np.triu(fisher, 1).T
        cross = np.array([[float(bi @ cj) for cj in c] for bi in b])
        # 1/2 tr(q d2S / d theta_i d theta_j), q = a a^T - S^-1
        second = np.diag(2.0 * grad)
        second[1, 2] = second[2, 1] = 2.0 * grad[2]
        d_ell2 = d_ell * (self.d2 / ell2)  # s^2 K (d2 / l^2)^2
        second[2, 2] = (0.5 * (float(a @ d_ell2 @ a) - float(np.sum(inverse * d_ell2)))
                        - 2.0 * grad[2])
        hessian = second - 0.5 * (cross + cross.T) + fisher  # of ln E
        return -log_e, -grad, -hessian, fisher


def _best(evidence: _KernelEvidence | LinearEvidence, starts: list[np.ndarray],
          bounds: list[tuple[float, float]]) -> tuple[float, np.ndarray, float]:
    """The lowest -(ln E + ln hyperprior) of projected Newton (`bounded_newton`) from
    each start: (its value, theta, ln E there)."""
    best: tuple[float, np.ndarray] | None = None
    for theta0 in starts:
        theta, value = bounded_newton.minimise(evidence.newton_parts, theta0, bounds)
        if best is None or value < best[0]:
            best = (value, theta)
    assert best is not None
    return best[0], best[1], evidence.log_evidence(best[1], best[0])


def _white_noise_best(r: np.ndarray, bounds: tuple[float, float]
                      ) -> tuple[float, np.ndarray, float]:
    """`_best` of the evidence of residuals r with no parameters and no discrepancy (S =
    sigma_L^2 I), in closed form: ln E = -|r|^2 / (2 sigma_L^2) - N ln sigma_L - N/2 ln 2 pi
    is largest at sigma_L^2 = |r|^2 / N (within `bounds` of ln sigma_L)."""
    n = r.size
    log_sigma = float(np.clip(0.5 * np.log(max(float(r @ r), 1e-300) / n), *bounds))
    log_e = (-0.5 * float(r @ r) * np.exp(-2.0 * log_sigma) - n * log_sigma
             - 0.5 * n * np.log(2.0 * np.pi))
    return -log_e, np.array([log_sigma]), log_e


def _sigma_bounds(sigma_start_mm: float, fixed_sigma: bool) -> tuple[float, float]:
    """ln sigma_L's bounds: held at the start when configured (--length-sigma)."""
    return ((np.log(sigma_start_mm),) * 2 if fixed_sigma
            else tuple(np.log(SIGMA_BOUNDS_MM)))  # type: ignore[return-value]


def choose_hyper(problem: Problem, x: np.ndarray, groups: list[str | None],
                 start: dict[str, float], tau: float | None, sigma_start_mm: float, *,
                 fixed_factors: bool = False, fixed_sigma: bool = False) -> Hyper:
    """The physical fit's hyperparameters (sigma_L and every alpha_g, no discrepancy) by the
    evidence on the linearisation of the MAP `problem` at x (module docstring);
    `fixed_factors`: the groups' factors held at 1 (the tolerances as they stand);
    `fixed_sigma`: sigma_L held at `sigma_start_mm` (a configured --length-sigma)."""
    names = sorted({g for g in groups if g is not None})
    if fixed_factors:
        groups, start = [None] * len(groups), {}
    r, jac = problem.residuals_and_jacobian(x)
    r_m = r - jac @ (x - problem.prior_mean)
    evidence = LinearEvidence(jac, r_m, problem.unscaled_prior_sigma, groups, tau)
    u0 = [np.log(np.clip(start.get(g, 1.0), *FACTOR_BOUNDS)) for g in evidence.names]
    bounds = ([_sigma_bounds(sigma_start_mm, fixed_sigma)]
              + [tuple(np.log(FACTOR_BOUNDS))] * len(u0))
    _, theta, log_e = _best(evidence, [np.r_[np.log(sigma_start_mm), u0]], bounds)
    factors = ({g: 1.0 for g in names} if fixed_factors else
               {g: float(np.exp(theta[1 + i])) for i, g in enumerate(names)})
    return Hyper(factors, float(np.exp(theta[0])), 0.0, 0.0, log_e, 0.0)


def covariance(hyper: Hyper, joints_deg: np.ndarray) -> np.ndarray:
    """C = sigma_L^2 I + s^2 K over the poses (N, N)."""
    n = np.asarray(joints_deg).shape[0]
    c = hyper.length_sigma_mm**2 * np.eye(n)
    if hyper.has_discrepancy:
        c = c + hyper.amplitude_mm**2 * kernel(joints_deg, joints_deg, hyper.length_scale_deg)
    return c


class _Whitening:
    """Multiplication by C^-1/2 (the inverse Cholesky factor of `covariance`): a scale
    when C is sigma_L^2 I (no discrepancy), else the triangular matrix."""

    def __init__(self, hyper: Hyper, joints_deg: np.ndarray) -> None:
        self.scale = 1.0 / hyper.length_sigma_mm
        self.root = None
        if hyper.has_discrepancy:
            self.root = np.linalg.inv(np.linalg.cholesky(covariance(hyper, joints_deg)))

    def __call__(self, v: np.ndarray) -> np.ndarray:
        return self.scale * v if self.root is None else self.root @ v


def refit(problem: Problem, x: np.ndarray, hyper: Hyper, joints_deg: np.ndarray,
          prior_sigma: np.ndarray, rows: np.ndarray | None = None,
          free: np.ndarray | None = None) -> np.ndarray:
    """The GLS MAP estimate (module docstring) on `rows` (default all), from x, moving only
    the positions `free` of x (default all) with the prior sigmas `prior_sigma`: each
    Gauss-Newton step from the normal equations (one Cholesky of the k x k posterior
    precision; the prior keeps it well conditioned), halved until the cost falls, until
    the step's predicted or actual decrease is below REFIT_RTOL of the cost."""
    rows = np.arange(problem.n_poses) if rows is None else np.asarray(rows, int)
    moving = np.arange(x.size) if free is None else np.asarray(free, int)
    white = _Whitening(hyper, np.asarray(joints_deg)[rows])
    mean, sigma = problem.prior_mean, np.asarray(prior_sigma, float)
    prior_precision = np.diag(1.0 / sigma[moving] ** 2)
    x = np.asarray(x, float).copy()

    def evaluate(at: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        r, jac = problem.residuals_and_jacobian(at)
        z = (at - mean)[moving] / sigma[moving]
        w = white(r[rows])
        return w, white(jac[np.ix_(rows, moving)]), float(w @ w + z @ z)

    w, w_jac, cost = evaluate(x)
    for _ in range(REFIT_ITERATIONS):
        gradient = w_jac.T @ w + (x - mean)[moving] / sigma[moving] ** 2
        try:
            chol = np.linalg.cholesky(w_jac.T @ w_jac + prior_precision)
        except np.linalg.LinAlgError:
            break
        step = -np.linalg.solve(chol.T, np.linalg.solve(chol, gradient))
        if -float(gradient @ step) < REFIT_RTOL * max(cost, 1e-300):
            break  # the Gauss-Newton model's own decrease (g^T A^-1 g / 2) is below it
        for _ in range(20):
            trial = x.copy()
            trial[moving] += step
            w_t, w_jac_t, cost_t = evaluate(trial)
            if cost_t <= cost:
                break
            step = step / 2.0
        else:
            break
        improvement = (cost - cost_t) / max(cost, 1e-300)
        x, w, w_jac, cost = trial, w_t, w_jac_t, cost_t
        if improvement < REFIT_RTOL:
            break
    return x


def fitted_residuals(problem: Problem, x: np.ndarray) -> np.ndarray:
    """The residuals at x of a fit that has just evaluated its Jacobian there (`refit`),
    from that evaluation (the problem's memo) rather than a fresh prediction."""
    return problem.residuals_and_jacobian(x)[0]


def conditioned(problem: Problem, x: np.ndarray, hyper: Hyper, joints_deg: np.ndarray,
                rows: np.ndarray | None = None) -> Discrepancy | None:
    """The discrepancy conditioned on the physical residuals at x of `rows` (default all);
    None when the evidence chose none."""
    if not hyper.has_discrepancy:
        return None
    rows = np.arange(problem.n_poses) if rows is None else np.asarray(rows, int)
    residual = -fitted_residuals(problem, x)[rows]  # measured - physical model
    return Discrepancy(hyper.amplitude_mm, hyper.length_scale_deg, hyper.length_sigma_mm,
                       np.asarray(joints_deg, float)[rows], residual, hyper.log_evidence_gain)


def discrepancy_hyper(residual_mm: np.ndarray, joints_deg: np.ndarray, sigma_start_mm: float,
                      fixed_sigma: bool = False) -> Hyper:
    """The discrepancy's hyperparameters (and sigma_L) for the residuals of a physical fit,
    by the same evidence with no parameters left to integrate (amplitude 0 when it does
    not earn GAIN_THRESHOLD over none)."""
    r = np.asarray(residual_mm, float)
    d2 = _squared_distances(joints_deg)
    sigma_bounds = _sigma_bounds(sigma_start_mm, fixed_sigma)
    none = _white_noise_best(r, sigma_bounds)
    amplitude = max(float(np.std(r)), 2 * AMPLITUDE_BOUNDS_MM[0])
    found = _best(_KernelEvidence(r, d2),
                  [np.r_[np.log(sigma_start_mm), np.log(amplitude), np.log(ell)]
                   for ell in LENGTH_SCALE_STARTS_DEG],
                  [sigma_bounds, tuple(np.log(AMPLITUDE_BOUNDS_MM)),
                   tuple(np.log(LENGTH_SCALE_BOUNDS_DEG))])
    gain = none[0] - found[0]
    if gain <= GAIN_THRESHOLD:
        return Hyper({}, float(np.exp(none[1][0])), 0.0, 0.0, none[2], float(gain))
    theta = found[1]
    return Hyper({}, float(np.exp(theta[0])), float(np.exp(theta[-2])),
                 float(np.exp(theta[-1])), found[2], float(gain))


def held_out(problem: Problem, x: np.ndarray, hyper: Hyper, joints_deg: np.ndarray,
             prior_sigma: np.ndarray, folds: list[np.ndarray],
             predicts: tuple[Hyper | None, ...] = (None,),
             insides: dict[bytes, np.ndarray] | None = None) -> list[np.ndarray]:
    """Held-out residuals (predicted - measured) of every pose in `folds`, one array for
    each of `predicts`: each fold's physical fit on the other rows (`refit` from x with
    `hyper`, once for all of them), plus the discrepancy of that `predicts` entry (None:
    none) conditioned on them. Poses in no fold are NaN. `insides`: which held-out poses
    lie inside their fold's training envelope, by fold, kept for the next call."""
    insides = {} if insides is None else insides
    joints = np.asarray(joints_deg, float)
    out = [np.full(problem.n_poses, np.nan) for _ in predicts]
    for test in folds:
        train = np.setdiff1d(np.arange(problem.n_poses), test)
        x_fold = refit(problem, x, hyper, joints, prior_sigma, train)
        r = fitted_residuals(problem, x_fold)
        inside = None
        for held, predict in zip(out, predicts, strict=True):
            held[test] = r[test]
            found = None if predict is None else conditioned(problem, x_fold, predict,
                                                             joints, train)
            if found is None:
                continue
            if inside is None:  # inside the training poses' envelope only, as a calibration
                key = np.asarray(test, np.int64).tobytes()
                if key not in insides:
                    insides[key] = Envelope.from_joints(joints[train]).contains(joints[test])
                inside = insides[key]
            held[test[inside]] += found.predict_mm(joints[test[inside]])
    return out


def posterior_sigma(problem: Problem, x: np.ndarray, hyper: Hyper, joints_deg: np.ndarray,
                    prior_sigma: np.ndarray) -> np.ndarray:
    """The Laplace posterior sigma of x: sqrt diag (J^T C^-1 J + diag(1 / p^2))^-1."""
    white = _Whitening(hyper, joints_deg)(problem.residuals_and_jacobian(x)[1])
    precision = white.T @ white + np.diag(1.0 / np.asarray(prior_sigma, float) ** 2)
    try:
        return np.sqrt(np.clip(np.diag(np.linalg.inv(precision)), 0.0, None))
    except np.linalg.LinAlgError:
        return np.full(x.size, np.nan)


def region_folds(joints_deg: np.ndarray) -> list[tuple[str, np.ndarray]]:
    """Leave-region-out folds: for joints 1-3, the poses below the 10th or above the 90th
    percentile of that joint (the central 80 % trains)."""
    q = np.asarray(joints_deg, float)
    out = []
    for j in REGION_JOINTS:
        low, high = np.quantile(q[:, j], [REGION_TAIL, 1.0 - REGION_TAIL])
        tails = np.flatnonzero((q[:, j] < low) | (q[:, j] > high))
        if tails.size:
            out.append((f"q{j + 1}", tails))
    return out


def nominal_held_out(problem: Problem, joints_deg: np.ndarray, nuisance: np.ndarray,
                     test: np.ndarray) -> np.ndarray:
    """Held-out residual of the nominal kinematics at `test`, its anchor and cable zero
    (the positions `nuisance` of x) fitted on the other rows by least squares."""
    train = np.setdiff1d(np.arange(problem.n_poses), test)
    x = problem.prior_mean.copy()
    white = Hyper({}, 1.0, 0.0, 0.0, 0.0, 0.0)
    loose = np.full(x.size, 1e6)
    x = refit(problem, x, white, joints_deg, loose, train, nuisance)
    return fitted_residuals(problem, x)[test]
