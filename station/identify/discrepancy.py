r"""Fitting the model discrepancy (`station.model.discrepancy`) with the physical model.

With a discrepancy the cable lengths' covariance is C = sigma_L^2 I + s^2 K (K the
kernel over the poses' joints, length scale l), without one sigma_L^2 I. Linearised at the
MAP estimate x_hat, r(m + d) ~ r_m + J d with d ~ N(0, P^2) (P the prior sigmas, each
group g scaled by alpha_g), the lengths' marginal is r_m ~ N(0, S), S = C + J P^2 J^T, and

    ln E = -1/2 r_m^T S^-1 r_m - 1/2 ln |S| - N/2 ln 2 pi

(Rasmussen & Williams 2006, eq. 5.8, with the physical parameters integrated out as a
linear model's; O'Hagan 1978). Hyperparameters maximise ln E + sum_g ln N(ln alpha_g; 0,
tau^2), the groups' log-normal hyperprior (`prior_scale`), by L-BFGS-B on their
logarithms with the analytic gradient d ln E / d theta = 1/2 tr((a a^T - S^-1)
dS/d theta), a = S^-1 r_m (ibid. eq. 5.9), in two steps (`station.identify.candidates`
says why): the physical fit's sigma_L and alpha_g without a discrepancy (`choose_hyper`),
then s, l and sigma_L on that fit's residuals with no parameter left (`discrepancy_hyper`).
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
from station.identify.index_sets import others
from station.identify.order_stats import quantile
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


class _Evidence:
    """-(ln E + ln hyperprior) and its gradient in theta = [ln sigma_L, ln alpha_g...,
    (ln s, ln l)] for one linearisation."""

    def __init__(self, r_m: np.ndarray, jac: np.ndarray, base_sigma: np.ndarray,
                 groups: list[str | None], d2: np.ndarray, tau: float | None,
                 with_gp: bool) -> None:
        self.r_m, self.jac, self.d2, self.tau, self.with_gp = r_m, jac, d2, tau, with_gp
        self.names = sorted({g for g in groups if g is not None})
        self.members = [np.array([k for k, h in enumerate(groups) if h == g])
                        for g in self.names]
        self.base2 = np.asarray(base_sigma, float) ** 2
        fixed = np.array([g is None for g in groups], bool)
        jf = jac[:, fixed]
        self.s_fixed = (jf * self.base2[fixed]) @ jf.T
        self.group_terms = [(jac[:, k] * self.base2[k]) @ jac[:, k].T for k in self.members]

    def parts(self, theta: np.ndarray) -> tuple[float, np.ndarray]:
        """(-(ln E + ln hyperprior), its gradient) at theta; inf where S is not positive
        definite."""
        value, gradient, _, _ = self._evaluate(theta, second=False)
        return value, gradient

    def newton_parts(self, theta: np.ndarray
                     ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """`parts` and the Hessian of the same, with the Fisher information (its
        expectation, positive semi-definite) as the fallback (`bounded_newton`)."""
        return self._evaluate(theta, second=True)

    def _evaluate(self, theta: np.ndarray, second: bool
                  ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        n = self.r_m.size
        sigma2 = np.exp(2.0 * theta[0])
        g = len(self.names)
        factors2 = np.exp(2.0 * theta[1:1 + g])
        s = sigma2 * np.eye(n) + self.s_fixed
        for f2, term in zip(factors2, self.group_terms, strict=True):
            s = s + f2 * term
        k = None
        if self.with_gp:
            amp2, ell = np.exp(2.0 * theta[-2]), np.exp(theta[-1])
            k = np.exp(-0.5 * self.d2 / ell**2)
            s = s + amp2 * k
        m = theta.size
        try:
            chol = np.linalg.cholesky(s)
        except np.linalg.LinAlgError:
            return np.inf, np.zeros_like(theta), np.eye(m), np.eye(m)
        inverse = np.linalg.inv(s)  # (numpy's inverse of the triangular factor is slower)
        inverse = 0.5 * (inverse + inverse.T)
        a = inverse @ self.r_m
        log_e = (-0.5 * float(self.r_m @ a) - float(np.sum(np.log(np.diag(chol))))
                 - 0.5 * n * np.log(2.0 * np.pi))
        q = np.outer(a, a) - inverse
        grad = np.empty_like(theta)
        grad[0] = sigma2 * np.trace(q)
        for i, (f2, term) in enumerate(zip(factors2, self.group_terms, strict=True)):
            grad[1 + i] = f2 * float(np.sum(q * term))
        u = theta[1:1 + g]
        hyper = 0.0
        if self.tau is not None:
            hyper = float(np.sum(-0.5 * (u / self.tau) ** 2))
            grad[1:1 + g] -= u / self.tau**2
        scaled_d2 = None
        if k is not None:
            amp2, ell = np.exp(2.0 * theta[-2]), np.exp(theta[-1])
            qk = q * k
            scaled_d2 = self.d2 / ell**2
            grad[-2] = amp2 * float(np.sum(qk))
            grad[-1] = 0.5 * amp2 * float(np.sum(qk * self.d2)) / ell**2
        self.last_log_evidence = log_e
        if not second:
            return -(log_e + hyper), -grad, np.empty((0, 0)), np.empty((0, 0))
        b, c, fisher = self._second_parts(sigma2, factors2, inverse, a, k, scaled_d2,
                                          0.0 if k is None else amp2)
        # 1/2 tr(q d2S/d theta_i d theta_j), the gradient of ln E alone being 1/2 tr(q D_i):
        # 2 grad_i on the diagonal for the exp(2 theta) terms
        plain = grad.copy()
        if self.tau is not None:
            plain[1:1 + g] += u / self.tau**2
        second_terms = np.zeros((m, m))
        exp_terms = m - (2 if k is not None else 0)
        second_terms[np.arange(exp_terms), np.arange(exp_terms)] = 2.0 * plain[:exp_terms]
        if k is not None:
            second_terms[-2, -2] = 2.0 * plain[-2]
            second_terms[-2, -1] = second_terms[-1, -2] = 2.0 * plain[-1]
            second_terms[-1, -1] = (0.5 * amp2 * float(np.sum(q * k * scaled_d2**2))
                                    - 2.0 * plain[-1])
        hessian = _ln_e_hessian(second_terms, b, c, fisher)
        prior = np.zeros((m, m))
        if self.tau is not None:
            prior[np.arange(1, 1 + g), np.arange(1, 1 + g)] = 1.0 / self.tau**2
        return -(log_e + hyper), -grad, prior - hessian, prior + fisher

    def _second_parts(self, sigma2: float, factors2: np.ndarray, inverse: np.ndarray,
                      a: np.ndarray, k: np.ndarray | None, scaled_d2: np.ndarray | None,
                      amp2: float) -> tuple[list[np.ndarray], list[np.ndarray], np.ndarray]:
        """For each theta_i, b_i = D_i a and c_i = S^-1 D_i a (D_i = dS/d theta_i), and the
        Fisher information 1/2 tr(S^-1 D_i S^-1 D_j). A group's D_g = J_g diag(w) J_g^T
        (w = 2 alpha_g^2 s_j^2) enters through Z = S^-1 J and M = J^T Z, never as an N x N
        product: tr(S^-1 D_g S^-1 D_h) = sum w_j w_l M_jl^2, tr(S^-1 S^-1 D_g) = sum w_j
        |Z_j|^2; sigma_L's D = 2 sigma_L^2 I; the kernel's two, dense."""
        n = a.size
        s_inv_a = inverse @ a
        b = [2.0 * sigma2 * a]
        c = [2.0 * sigma2 * s_inv_a]
        weights = [2.0 * f2 * self.base2[members] for f2, members in
                   zip(factors2, self.members, strict=True)]
        z = inverse @ self.jac if self.members else np.zeros((n, 0))
        m_full = self.jac.T @ z
        for w, members in zip(weights, self.members, strict=True):
            t = w * (self.jac[:, members].T @ a)
            b.append(self.jac[:, members] @ t)
            c.append(z[:, members] @ t)
        dense = [] if k is None else [2.0 * amp2 * k, amp2 * k * scaled_d2]
        w_dense = [inverse @ d for d in dense]  # S^-1 D_i
        for d, wd in zip(dense, w_dense, strict=True):
            b.append(d @ a)
            c.append(wd @ a)
        size = 1 + len(weights) + len(dense)
        trace = np.zeros((size, size))  # tr(S^-1 D_i S^-1 D_j)
        trace[0, 0] = 4.0 * sigma2**2 * float(np.sum(inverse * inverse))
        z2 = np.sum(z * z, axis=0)
        for i, (w, members) in enumerate(zip(weights, self.members, strict=True), start=1):
            trace[0, i] = trace[i, 0] = 2.0 * sigma2 * float(w @ z2[members])
            for j, (w2, columns) in enumerate(zip(weights, self.members, strict=True),
                                              start=1):
                trace[i, j] = float(w @ (m_full[np.ix_(members, columns)] ** 2) @ w2)
            for j, wd in enumerate(w_dense, start=1 + len(weights)):
                jg, zg = self.jac[:, members], z[:, members]
                trace[i, j] = trace[j, i] = float(np.einsum("nj,nm,mj,j->", jg, wd, zg, w))
        first_dense = 1 + len(weights)
        for i, wd in enumerate(w_dense, start=first_dense):
            trace[0, i] = trace[i, 0] = 2.0 * sigma2 * float(np.sum(inverse * wd.T))
            for j, wd2 in enumerate(w_dense, start=first_dense):
                trace[i, j] = float(np.sum(wd * wd2.T))
        return b, c, 0.5 * trace


def _ln_e_hessian(second_terms: np.ndarray, b: list[np.ndarray], c: list[np.ndarray],
                  fisher: np.ndarray) -> np.ndarray:
    """d2 ln E / d theta_i d theta_j = 1/2 tr(q D_ij) - (D_i a).(S^-1 D_j a)
    + 1/2 tr(S^-1 D_i S^-1 D_j) (Rasmussen & Williams 2006, eq. 5.9 differentiated)."""
    cross = np.array([[float(bi @ cj) for cj in c] for bi in b])
    return second_terms - cross + fisher


def _best(evidence: _Evidence, starts: list[np.ndarray], bounds: list[tuple[float, float]]
          ) -> tuple[float, np.ndarray, float]:
    """The lowest -(ln E + ln hyperprior) of projected Newton (`bounded_newton`) from
    each start: (its value, theta, ln E there)."""
    best: tuple[float, np.ndarray, float] | None = None
    for theta0 in starts:
        theta, value = bounded_newton.minimise(evidence.newton_parts, theta0, bounds)
        if best is None or value < best[0]:
            evidence.parts(theta)
            best = (value, theta, evidence.last_log_evidence)
    assert best is not None
    return best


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
    evidence = _Evidence(r_m, jac, problem.unscaled_prior_sigma, groups, np.zeros((0, 0)),
                         tau, with_gp=False)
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
    precision; the prior keeps it well conditioned), halved until the cost falls."""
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


def conditioned(problem: Problem, x: np.ndarray, hyper: Hyper, joints_deg: np.ndarray,
                rows: np.ndarray | None = None) -> Discrepancy | None:
    """The discrepancy conditioned on the physical residuals at x of `rows` (default all);
    None when the evidence chose none."""
    if not hyper.has_discrepancy:
        return None
    rows = np.arange(problem.n_poses) if rows is None else np.asarray(rows, int)
    residual = -problem.residuals(x)[rows]  # measured - physical model
    return Discrepancy(hyper.amplitude_mm, hyper.length_scale_deg, hyper.length_sigma_mm,
                       np.asarray(joints_deg, float)[rows], residual, hyper.log_evidence_gain)


def discrepancy_hyper(residual_mm: np.ndarray, joints_deg: np.ndarray, sigma_start_mm: float,
                      fixed_sigma: bool = False) -> Hyper:
    """The discrepancy's hyperparameters (and sigma_L) for the residuals of a physical fit,
    by the same evidence with no parameters left to integrate (amplitude 0 when it does
    not earn GAIN_THRESHOLD over none)."""
    r = np.asarray(residual_mm, float)
    d2 = _squared_distances(joints_deg)
    empty = np.zeros((r.size, 0))
    sigma_bounds = _sigma_bounds(sigma_start_mm, fixed_sigma)
    none = _white_noise_best(r, sigma_bounds)
    amplitude = max(float(np.std(r)), 2 * AMPLITUDE_BOUNDS_MM[0])
    found = _best(_Evidence(r, empty, np.zeros(0), [], d2, None, True),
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
             predicts: tuple[Hyper | None, ...] = (None,)) -> list[np.ndarray]:
    """Held-out residuals (predicted - measured) of every pose in `folds`, one array for
    each of `predicts`: each fold's physical fit on the other rows (`refit` from x with
    `hyper`, once for all of them), plus the discrepancy of that `predicts` entry (None:
    none) conditioned on them. Poses in no fold are NaN."""
    joints = np.asarray(joints_deg, float)
    out = [np.full(problem.n_poses, np.nan) for _ in predicts]
    for test in folds:
        train = others(problem.n_poses, test)
        x_fold = refit(problem, x, hyper, joints, prior_sigma, train)
        r = problem.residuals(x_fold)
        inside = None
        for held, predict in zip(out, predicts, strict=True):
            held[test] = r[test]
            found = None if predict is None else conditioned(problem, x_fold, predict,
                                                             joints, train)
            if found is None:
                continue
            if inside is None:  # inside the training poses' envelope only, as a calibration
                inside = Envelope.from_joints(joints[train]).contains(joints[test])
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
        low, high = quantile(q[:, j], [REGION_TAIL, 1.0 - REGION_TAIL])
        tails = np.flatnonzero((q[:, j] < low) | (q[:, j] > high))
        if tails.size:
            out.append((f"q{j + 1}", tails))
    return out


def nominal_held_out(problem: Problem, joints_deg: np.ndarray, nuisance: np.ndarray,
                     test: np.ndarray) -> np.ndarray:
    """Held-out residual of the nominal kinematics at `test`, its anchor and cable zero
    (the positions `nuisance` of x) fitted on the other rows by least squares."""
    train = others(problem.n_poses, test)
    x = problem.prior_mean.copy()
    white = Hyper({}, 1.0, 0.0, 0.0, 0.0, 0.0)
    loose = np.full(x.size, 1e6)
    x = refit(problem, x, white, joints_deg, loose, train, nuisance)
    return problem.residuals(x)[test]
