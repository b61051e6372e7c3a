r"""The prior's scale chosen by the data: type-II maximum likelihood (the Laplace evidence).

The tolerance prior keeps its shape (each parameter's sigma s_j, `station.identify.prior`)
but each kind g of parameter gets a scale factor alpha_g: the DH lengths, the DH angles,
and each term family (the cell's anchor, hook and cable zero keep their measured sigmas).
The factors and the cable-length sigma sigma_L maximise the evidence p(L | alpha,
sigma_L), the probability of the measured lengths with the parameters integrated out
(MacKay, "Bayesian interpolation", Neural Computation 4, 1992; Bishop, "Pattern
Recognition and Machine Learning", 2006, sec. 3.5). Linearised at the MAP estimate
x_hat, r(m + delta) ~ r_m + J delta with r_m = r(x_hat) - J (x_hat - m), the evidence
is Gaussian and exact for that linear model:

    A = J^T J / sigma_L^2 + diag(1 / (alpha s)^2)            (the posterior precision)
    delta = -A^-1 J^T r_m / sigma_L^2                        (the MAP step)
    ln E = -1/2 [ |r_m + J delta|^2 / sigma_L^2 + sum_j (delta_j / (alpha s_j))^2 ]
           - 1/2 ln |A| - sum_j ln(alpha s_j) - N ln sigma_L - N/2 ln 2 pi.

It is maximised by MacKay's fixed point: with gamma_j = 1 - (A^-1)_jj / (alpha s_j)^2
(how much the data determine parameter j),

    alpha_g^2 = sum_{j in g} (delta_j / s_j)^2 / sum_{j in g} gamma_j,
    sigma_L^2 = |r_m + J delta|^2 / (N - sum_j gamma_j),

the stationarity conditions of ln E (`linear_evidence`). `maximise` solves them by
projected Newton with ln E's closed-form Hessian (`bounded_newton`, a few steps), not by
iterating the fixed point, which crawls when a group is pushed far from 1 (tens of
iterations on RobotCali); `calibrate` then refits the nonlinear model at the new factors
and repeats until they settle.

A scale with no prior of its own is a switch: when the data carry an error the model
lacks, the fixed point widens whichever group can absorb it without limit and narrows
the others to nothing. So each factor has a log-normal hyperprior, u_g = ln alpha_g ~
N(0, tau^2) (tau from the robot file's [prior_scale] factor_1sigma), and the factors
maximise ln E + sum_g ln p(u_g) (type-II MAP; Gelman, "Prior distributions for variance
parameters in hierarchical models", Bayesian Analysis 1, 2006, on weakly informative
priors for group scales). Since d ln E / d u_g = z2_g exp(-2 u_g) - gamma_g (z2_g =
sum_{j in g} (delta_j / s_j)^2), each factor's condition becomes

    z2_g exp(-2 u_g) - gamma_g - u_g / tau^2 = 0,

which tends to MacKay's as tau grows. The factors stay within SCALE_BOUNDS, a numerical
guard. `pushed`
names the groups the data hold more than PUSH_SIGMAS hyperprior sigmas from 1: an error
source the model lacks, which a group of well-determined parameters can absorb against
any hyperprior (`station.identify.candidates` then keeps the tolerances as they stand).
`curve` gives ln E on a grid of each factor (the others at their
optimum, sigma_L re-estimated), CAL.json's `prior.scale.curve`. With ln E the same for
any model, `auto` compares term families by it (`station.identify.term_select`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from station.identify import bounded_newton
from station.identify.linear_evidence import LinearEvidence

SCALE_BOUNDS = (0.05, 100.0)
SIGMA_CEILING_MM = 1e6  # sigma_L's upper bound in the search (a numerical guard only)
CURVE_FACTORS = np.geomspace(0.1, 100.0, 16)
PUSH_SIGMAS = 2.0  # a factor beyond tau^PUSH_SIGMAS either way: the data push the hyperprior
LENGTHS, ANGLES = "lengths", "angles"


@dataclass
class ScaleFit:
    """The evidence's optimum on one linearisation: a factor per group, sigma_L, ln E."""

    factors: dict[str, float]
    length_sigma_mm: float
    log_evidence: float
    gamma: float  # the parameters the data determine, sum_j gamma_j
    curve: dict[str, list[list[float]]] = field(default_factory=dict)
    hyper_log_sigma: float | None = None  # tau of the hyperprior ln alpha ~ N(0, tau^2)

    def pushed(self) -> dict[str, float]:
        """The groups whose factor lies beyond PUSH_SIGMAS hyperprior sigmas, with it."""
        return pushed_factors(self.factors, self.hyper_log_sigma)


def pushed_factors(factors: dict[str, float], tau: float | None) -> dict[str, float]:
    """The factors beyond PUSH_SIGMAS sigmas of the hyperprior ln alpha ~ N(0, tau^2) (tau
    None: no hyperprior, none), by group name: the data push them."""
    if tau is None:
        return {}
    limit = PUSH_SIGMAS * tau
    return {g: v for g, v in sorted(factors.items()) if abs(np.log(v)) > limit}


def log_hyperprior(factors: dict[str, float], tau: float | None) -> float:
    """sum_g ln N(ln alpha_g; 0, tau^2): the hyperprior's log density at the factors."""
    if tau is None:
        return 0.0
    u = np.log(np.array(list(factors.values()), float))
    return float(np.sum(-0.5 * (u / tau) ** 2 - np.log(tau * np.sqrt(2.0 * np.pi))))


def groups_of(names: list[str], units: list[str], families: list[str | None]) -> list[str | None]:
    """The scale group of each free parameter: "lengths" / "angles" for the 24 DH entries
    (by unit), the family name for a term, None (not scaled) for anchor, hook, cable zero
    and anything else. `families[k]` is the term family of parameter k (None: geometric)."""
    out: list[str | None] = []
    for name, unit, family in zip(names, units, families, strict=True):
        if family is not None:
            out.append(family)
        elif name.startswith(("anchor", "hook", "cable_zero")) or name.startswith("offset"):
            out.append(None)
        else:
            out.append(LENGTHS if unit == "mm" else ANGLES)
    return out


def _posterior(jac: np.ndarray, r_m: np.ndarray, prior: np.ndarray, sigma: float
               ) -> tuple[np.ndarray, np.ndarray, float, float]:
    """delta, diag(A^-1), the cost at delta and ln |A| for prior sigmas `prior` (k,)."""
    information = jac.T @ jac / sigma**2
    precision = information + np.diag(1.0 / prior**2)
    chol = np.linalg.cholesky(precision)
    rhs = -jac.T @ r_m / sigma**2
    inverse = np.linalg.inv(chol)  # L^-1: A^-1 = L^-T L^-1
    delta = inverse.T @ (inverse @ rhs)
    diag = np.sum(inverse**2, axis=0)
    fitted = r_m + jac @ delta
    cost = float(fitted @ fitted) / sigma**2 + float(np.sum((delta / prior) ** 2))
    return delta, diag, cost, 2.0 * float(np.sum(np.log(np.diag(chol))))


def log_evidence(jac: np.ndarray, r_m: np.ndarray, prior: np.ndarray, sigma: float) -> float:
    """ln E of the linear model (module docstring) at prior sigmas `prior` and sigma_L."""
    _, _, cost, logdet = _posterior(jac, r_m, prior, sigma)
    n = r_m.size
    return float(-0.5 * cost - 0.5 * logdet - np.sum(np.log(prior)) - n * np.log(sigma)
                 - 0.5 * n * np.log(2.0 * np.pi))


def maximise(jac: np.ndarray, r_m: np.ndarray, base_sigma: np.ndarray,
             groups: list[str | None], length_sigma_mm: float, factors: dict[str, float],
             *, estimate_sigma: bool = True, sigma_floor_mm: float = 1e-3,
             hyper_log_sigma: float | None = None) -> ScaleFit:
    """The evidence's optimum over the factors of `groups` (and sigma_L, unless not
    `estimate_sigma`) on the linear model r_m + J delta (module docstring), from `factors`
    (missing: 1) and `length_sigma_mm`; with `hyper_log_sigma` (tau), each factor under
    the log-normal hyperprior ln alpha ~ N(0, tau^2)."""
    evidence = LinearEvidence(jac, r_m, base_sigma, groups, hyper_log_sigma)
    names = evidence.names
    log_sigma = float(np.log(max(float(length_sigma_mm), sigma_floor_mm)))
    sigma_bounds = ((log_sigma, log_sigma) if not estimate_sigma
                    else (float(np.log(sigma_floor_mm)), float(np.log(SIGMA_CEILING_MM))))
    start = np.r_[log_sigma, [np.log(np.clip(factors.get(g, 1.0), *SCALE_BOUNDS))
                              for g in names]]
    theta, _ = bounded_newton.minimise(
        evidence.newton_parts, start, [sigma_bounds] + [tuple(np.log(SCALE_BOUNDS))] * len(names))
    current = {g: float(np.exp(theta[1 + i])) for i, g in enumerate(names)}
    sigma = float(np.exp(theta[0]))
    prior = evidence.prior(theta)
    _, diag, _, _ = _posterior(jac, r_m, prior, sigma)
    gamma_total = float(np.clip(1.0 - diag / prior**2, 0.0, 1.0).sum())
    return ScaleFit(current, sigma, log_evidence(jac, r_m, prior, sigma), gamma_total,
                    hyper_log_sigma=hyper_log_sigma)


def curve(jac: np.ndarray, r_m: np.ndarray, base_sigma: np.ndarray, groups: list[str | None],
          fit: ScaleFit) -> dict[str, list[list[float]]]:
    """[factor, ln E] on CURVE_FACTORS for each group, the other groups at their optimum
    and sigma_L at its own (the evidence's profile in that factor)."""
    out: dict[str, list[list[float]]] = {}
    for g in fit.factors:
        rows = []
        for value in CURVE_FACTORS:
            prior = np.asarray(base_sigma, float).copy()
            for h, factor in fit.factors.items():
                prior[[k for k, x in enumerate(groups) if x == h]] *= value if h == g else factor
            rows.append([float(value), log_evidence(jac, r_m, prior, fit.length_sigma_mm)])
        out[g] = rows
    return out


def linearised(residuals_mm: np.ndarray, jac: np.ndarray, x: np.ndarray, mean: np.ndarray
               ) -> np.ndarray:
    """r_m = r(x) - J (x - m): the residuals of the linear model at the prior mean."""
    return np.asarray(residuals_mm, float) - jac @ (np.asarray(x, float) - mean)
