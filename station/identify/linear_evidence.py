r"""The linear model's evidence as a function of sigma_L and the prior's group factors,
with its gradient and Hessian, in the parameters' space (k x k, never N x N).

The model and its evidence are `prior_scale`'s: r_m + J delta, delta ~ N(0, P^2), P_j =
s_j alpha_g(j) (alpha = 1 for parameters in no group), noise sigma_L; with
A = P^-2 + J^T J / sigma_L^2, the MAP step delta = -A^-1 J^T r_m / sigma_L^2, the fitted
residual e = r_m + J delta and gamma_j = 1 - (A^-1)_jj / P_j^2,

    ln E = -1/2 (|e|^2 / sigma_L^2 + |delta / P|^2) - 1/2 ln |A| - sum ln P_j
           - N ln sigma_L - N/2 ln 2 pi,

which is `discrepancy`'s -1/2 r_m^T S^-1 r_m - 1/2 ln |S| (S = sigma_L^2 I + J P^2 J^T) by
the Woodbury identity and the matrix determinant lemma. In theta = [ln sigma_L, ln
alpha_g ...] (Rasmussen & Williams 2006, eq. 5.9, with S^-1 r_m = e / sigma_L^2 and
J^T S^-1 J = P^-1 N P^-1, N = I - P^-1 A^-1 P^-1, so gamma_j = N_jj and y = delta / P):

    d ln E / d ln sigma_L = |e|^2 / sigma_L^2 - (N - sum_j gamma_j),
    d ln E / d ln alpha_g = sum_{j in g} (y_j^2 - gamma_j)            (MacKay's),

and the Hessian 1/2 tr(q dS_ij) - (dS_i a)^T S^-1 (dS_j a) + 1/2 tr(S^-1 dS_i S^-1 dS_j)
term by term in the same k x k quantities (d = delta / P^2, B = I - A^-1 P^-2):

    (sigma, sigma):  2 g_s - 4 (|e|^2 / sigma_L^2 - d^T A^-1 d) + 2 (N - 2 sum gamma + tr B^2)
    (sigma, g):      -4 sum_{j in g} (A^-1 d)_j d_j + 2 sum_{j in g} (A^-1 J^T J A^-1)_jj
                     / (sigma_L^2 P_j^2)
    (g, h):          [g = h] 2 g_g - 4 sum y_j N_jl y_l + 2 sum N_jl^2   (j in g, l in h)

(g_s, g_g the gradient's entries; the last term of each is the Fisher information,
`bounded_newton`'s fallback). With the groups' log-normal hyperprior, -u^2 / (2 tau^2)
is added. One evaluation is a k x k Cholesky and inverse and two N x k products.
"""

from __future__ import annotations

import numpy as np


class LinearEvidence:
    """-(ln E + ln hyperprior) over theta = [ln sigma_L, ln alpha_g for each group of
    `groups` in sorted order], for `bounded_newton` (module docstring)."""

    def __init__(self, jac: np.ndarray, r_m: np.ndarray, base_sigma: np.ndarray,
                 groups: list[str | None], tau: float | None) -> None:
        self.jac, self.r_m, self.tau = jac, np.asarray(r_m, float), tau
        self.base = np.asarray(base_sigma, float)
        self.names = sorted({g for g in groups if g is not None})
        self.members = [np.array([k for k, h in enumerate(groups) if h == g], int)
                        for g in self.names]
        self.indicator = np.zeros((len(self.names), self.base.size))  # [group, parameter]
        for i, members in enumerate(self.members):
            self.indicator[i, members] = 1.0
        self.gram = jac.T @ jac
        self.moment = jac.T @ self.r_m

    def prior(self, theta: np.ndarray) -> np.ndarray:
        """P (k,): the base sigmas with each group's factor exp(theta_g)."""
        return self.base * np.exp(self.indicator.T @ np.asarray(theta, float)[1:])

    def log_evidence(self, theta: np.ndarray, value: float) -> float:
        """ln E at theta, given f there (without the hyperprior)."""
        u = np.asarray(theta, float)[1:]
        return -value + (float(np.sum(0.5 * (u / self.tau) ** 2)) if self.tau is not None
                         else 0.0)

    def newton_parts(self, theta: np.ndarray
                     ) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
        """(f, gradient, Hessian, Fisher information) of f = -(ln E + ln hyperprior);
        f inf where A is not positive definite."""
        theta = np.asarray(theta, float)
        m, n, g = theta.size, self.r_m.size, len(self.names)
        sigma2 = float(np.exp(2.0 * theta[0]))
        p = self.prior(theta)
        p2 = p**2
        a_matrix = self.gram / sigma2 + np.diag(1.0 / p2)
        try:
            chol = np.linalg.cholesky(a_matrix)
        except np.linalg.LinAlgError:
            return np.inf, np.zeros(m), np.eye(m), np.eye(m)
        root = np.linalg.inv(chol)  # L^-1: A^-1 = L^-T L^-1
        a_inv = root.T @ root
        delta = -(a_inv @ self.moment) / sigma2
        e = self.r_m + self.jac @ delta
        ee = float(e @ e)
        y = delta / p
        gamma = 1.0 - np.diag(a_inv) / p2
        log_e = (-0.5 * (ee / sigma2 + float(y @ y)) - float(np.sum(np.log(np.diag(chol))))
                 - float(np.sum(np.log(p))) - 0.5 * n * np.log(sigma2)
                 - 0.5 * n * np.log(2.0 * np.pi))
        grad = np.empty(m)
        grad[0] = ee / sigma2 - (n - float(gamma.sum()))
        grad[1:] = self.indicator @ (y**2 - gamma)
        # the Hessian of ln E (module docstring); group sums through the indicator rows
        d = delta / p2
        a_inv_d = a_inv @ d
        normal = np.eye(p.size) - a_inv / np.outer(p, p)  # N = I - P^-1 A^-1 P^-1
        b = np.eye(p.size) - a_inv / p2[None, :]  # B = I - A^-1 P^-2
        spread = np.einsum("ij,ji->i", a_inv @ self.gram, a_inv)  # diag A^-1 J^T J A^-1
        member = self.indicator
        hessian = np.zeros((m, m))
        fisher = np.zeros((m, m))
        fisher[0, 0] = 2.0 * (n - 2.0 * float(gamma.sum()) + float(np.sum(b * b.T)))
        hessian[0, 0] = (2.0 * grad[0] - 4.0 * (ee / sigma2 - float(d @ a_inv_d))
                         + fisher[0, 0])
        if g:
            fisher[0, 1:] = fisher[1:, 0] = 2.0 * (member @ (spread / p2)) / sigma2
            hessian[0, 1:] = hessian[1:, 0] = -4.0 * (member @ (a_inv_d * d)) + fisher[0, 1:]
            fisher[1:, 1:] = 2.0 * (member @ normal**2 @ member.T)
            hessian[1:, 1:] = (-4.0 * (member @ (y[:, None] * normal * y[None, :]) @ member.T)
                               + fisher[1:, 1:] + np.diag(2.0 * grad[1:]))
        value = -log_e
        prior_curvature = np.zeros((m, m))
        if self.tau is not None and g:
            u = theta[1:]
            value += float(np.sum(0.5 * (u / self.tau) ** 2))
            grad[1:] -= u / self.tau**2
            prior_curvature[np.arange(1, m), np.arange(1, m)] = 1.0 / self.tau**2
        return value, -grad, prior_curvature - hessian, prior_curvature + fisher
