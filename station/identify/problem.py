r"""The problem every estimator solves: least squares, or MAP with a Gaussian prior.

r(x) = L_model(values(x)) - L_measured over the free parameters x; the other entries of
the full parameter vector are held at `base_values`. Estimators only see this interface.

Without a prior the objective is r itself (ordinary least squares). With a prior (mean
m, sigma s per free parameter) and a cable-length sigma sigma_L it is the augmented vector

    f(x) = [ r(x) / sigma_L ;  (x - m) / s ],      J_f = [ J / sigma_L ;  diag(1/s) ],

whose sum of squares is the negative log posterior up to a constant, so every
least-squares method minimises the MAP cost unchanged (`station.identify.prior`). The
covariance of the estimate is then the Laplace posterior (J_f^T J_f)^-1 (no RSS
scaling: sigma_L is the noise).

Poses with relative weights w_i (sigma_L^2 / sigma_i^2: a flying reading's variance
grows with the cable's speed) have r_i and its Jacobian row multiplied by sqrt(w_i)
(weighted least squares; sigma_L is then the sigma of a pose of weight 1).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass

import numpy as np

from station.model.measurement import CableModel

MEMO_SIZE = 8  # model evaluations each memo keeps (an LM step's x and candidate, a few more)


class Evaluations:
    """The last few evaluations of one cable model, by parameter vector: the estimators'
    last Jacobian is asked for again by the posterior sigma, the evidence, the effective
    parameters and the conditioning, and a fit's answer starts the next. The model is
    deterministic, so an answer from here is the one it would compute; predictions alone
    and with the Jacobian are kept apart (their arithmetic differs in the last bit)."""

    def __init__(self, model: CableModel) -> None:
        self.model = model
        self._lengths: OrderedDict[bytes, np.ndarray] = OrderedDict()
        self._with_jacobian: OrderedDict[bytes, tuple[np.ndarray, np.ndarray]] = OrderedDict()

    def predict(self, values: np.ndarray) -> np.ndarray:
        """`model.predict(values)` (read-only)."""
        key = np.ascontiguousarray(values, float).tobytes()
        found = self._lengths.get(key)
        if found is None:
            found = _frozen(self.model.predict(values))
            _remember(self._lengths, key, found)
        else:
            self._lengths.move_to_end(key)
        return found

    def predict_and_jacobian(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """`model.predict_and_jacobian(values)` (read-only)."""
        key = np.ascontiguousarray(values, float).tobytes()
        found = self._with_jacobian.get(key)
        if found is None:
            predicted, jac = self.model.predict_and_jacobian(values)
            found = (_frozen(predicted), _frozen(jac))
            _remember(self._with_jacobian, key, found)
        else:
            self._with_jacobian.move_to_end(key)
        return found


def _frozen(array: np.ndarray) -> np.ndarray:
    array = np.asarray(array)
    array.setflags(write=False)  # a caller that changed it would change the memo's answer
    return array


def _remember(entries: OrderedDict, key: bytes, value: object) -> None:
    entries[key] = value
    if len(entries) > MEMO_SIZE:
        entries.popitem(last=False)


class Problem:
    """Residuals and analytic Jacobian of a cable model over a subset of its parameters."""

    def __init__(
        self,
        model: CableModel,
        measured_mm: np.ndarray,
        free: np.ndarray,
        base_values: np.ndarray,
        prior_sigma: np.ndarray,
        *,
        prior_mean: np.ndarray | None = None,
        length_sigma_mm: float | None = None,
        weights: np.ndarray | None = None,
        evaluations: Evaluations | None = None,
    ):
        """prior_sigma (full vector): the plausible size of each parameter (the Kalman
        filters' initial covariance). prior_mean (full vector) given: the objective is
        MAP with that mean and prior_sigma, the cable residuals weighted by 1 /
        length_sigma_mm; None: least squares. weights (N,) given: each residual scaled by
        sqrt(weights) (module docstring). evaluations: the memo of `model`'s evaluations
        to share with another problem on it (default a new one; the problems derived from
        this one share it)."""
        self.model = model
        if evaluations is None or evaluations.model is not model:
            evaluations = Evaluations(model)
        self.evaluations = evaluations
        self.measured_mm = np.asarray(measured_mm, float)
        self.free = np.asarray(free, int)
        self.base_values = np.asarray(base_values, float)
        self.prior_sigma = np.asarray(prior_sigma, float)[self.free]  # plausible size of each x
        self.unscaled_prior_sigma = self.prior_sigma  # before `with_prior_scale`
        self.prior_mean = None if prior_mean is None else np.asarray(prior_mean, float)[self.free]
        if self.prior_mean is not None and not (length_sigma_mm and length_sigma_mm > 0):
            raise ValueError("a MAP problem needs a positive length_sigma_mm")
        self.length_sigma_mm = length_sigma_mm
        self.root_weight = None if weights is None else np.sqrt(np.asarray(weights, float))

    def _weigh(self, r: np.ndarray) -> np.ndarray:
        root = getattr(self, "root_weight", None)
        return r if root is None else root * r

    @property
    def has_prior(self) -> bool:
        return self.prior_mean is not None

    def with_length_sigma(self, length_sigma_mm: float) -> Problem:
        """The same MAP problem with another cable-length sigma."""
        other = type(self).__new__(type(self))
        other.__dict__.update(self.__dict__)
        other.length_sigma_mm = float(length_sigma_mm)
        return other

    def with_prior_scale(self, scale: np.ndarray) -> Problem:
        """The same MAP problem with each free parameter's prior sigma multiplied by
        `scale` (k,) (the data-chosen scale per kind, `station.identify.prior_scale`)."""
        other = type(self).__new__(type(self))
        other.__dict__.update(self.__dict__)
        other.prior_sigma = self.unscaled_prior_sigma * np.asarray(scale, float)
        return other

    @property
    def n_free(self) -> int:
        return int(self.free.size)

    @property
    def n_poses(self) -> int:
        return int(self.measured_mm.size)

    @property
    def names(self) -> list[str]:
        return [self.model.layout.names[i] for i in self.free]

    @property
    def x0(self) -> np.ndarray:
        return self.base_values[self.free].copy()

    def values(self, x: np.ndarray) -> np.ndarray:
        """The full parameter vector for free parameters x."""
        values = self.base_values.copy()
        values[self.free] = x
        return values

    def values_batch(self, xs: np.ndarray) -> np.ndarray:
        """Full parameter vectors (M, 31) for a batch of free-parameter vectors (M, k)."""
        values = np.tile(self.base_values, (xs.shape[0], 1))
        values[:, self.free] = xs
        return values

    def _memo(self) -> Evaluations:
        """The memo of this problem's model (a new one if a subclass replaced the model)."""
        memo = getattr(self, "evaluations", None)
        if memo is None or memo.model is not self.model:
            memo = self.evaluations = Evaluations(self.model)
        return memo

    def residuals(self, x: np.ndarray) -> np.ndarray:
        return self._weigh(self._memo().predict(self.values(x)) - self.measured_mm)

    def jacobian(self, x: np.ndarray) -> np.ndarray:
        return self.residuals_and_jacobian(x)[1]

    def residuals_batch(self, xs: np.ndarray) -> np.ndarray:
        """Residuals of M free-parameter vectors at once: (M, k) -> (M, N)."""
        return self._weigh(self.model.predict_many(self.values_batch(np.atleast_2d(xs)))
                           - self.measured_mm)

    def residuals_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        predicted, jac = self._memo().predict_and_jacobian(self.values(x))
        jac = jac[:, self.free]
        root = getattr(self, "root_weight", None)
        if root is not None:
            jac = root[:, None] * jac
        return self._weigh(predicted - self.measured_mm), jac

    def pose_prediction_batch(self, xs: np.ndarray, pose: int) -> np.ndarray:
        """Predicted length of one pose for M free-parameter vectors (M, k) -> (M,)."""
        return self.model.predict_batch(self.values_batch(xs), pose)

    # -- the objective the estimators minimise (sum of squares of f) -----------------------
    def objective(self, x: np.ndarray) -> np.ndarray:
        """f(x): r(x) without a prior, the augmented MAP vector with one (module doc)."""
        r = self.residuals(x)
        if self.prior_mean is None:
            return r
        return np.concatenate([r / self.length_sigma_mm, (x - self.prior_mean) / self.prior_sigma])

    def objective_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, jac = self.residuals_and_jacobian(x)
        if self.prior_mean is None:
            return r, jac
        return (
            np.concatenate([r / self.length_sigma_mm, (x - self.prior_mean) / self.prior_sigma]),
            np.vstack([jac / self.length_sigma_mm, np.diag(1.0 / self.prior_sigma)]),
        )

    def objective_jacobian(self, x: np.ndarray) -> np.ndarray:
        return self.objective_and_jacobian(x)[1]

    def cost_batch(self, xs: np.ndarray, residuals: np.ndarray) -> np.ndarray:
        """Sum of squares of f for M parameter vectors (M, k), given their residuals (M, N)."""
        cost = np.einsum("ij,ij->i", residuals, residuals)
        if self.prior_mean is None:
            return cost
        z = (np.atleast_2d(xs) - self.prior_mean) / self.prior_sigma
        return cost / self.length_sigma_mm**2 + np.einsum("ij,ij->i", z, z)

    def residuals_of(self, f: np.ndarray) -> np.ndarray:
        """The cable residuals (N,) in mm inside an objective vector f."""
        if self.prior_mean is None:
            return f
        return f[: self.n_poses] * self.length_sigma_mm

    def effective_parameters(self, x: np.ndarray) -> float:
        """How many parameters the data fit: tr(J (J^T J + sigma_L^2 S^-2)^-1 J^T) with a
        prior (the hat matrix's trace, MacKay 1992's gamma), k without one."""
        if self.prior_mean is None:
            return float(self.n_free)
        jac = self.residuals_and_jacobian(x)[1] / self.length_sigma_mm
        information = jac.T @ jac
        posterior = information + np.diag(1.0 / self.prior_sigma**2)
        return float(np.trace(np.linalg.solve(posterior, information)))

    def sigma(self, x: np.ndarray) -> np.ndarray:
        """Standard uncertainty of x: the posterior (J_f^T J_f)^-1 with a prior; without one
        Gauss-Newton's s^2 (J^T J)^-1, s^2 = RSS/(N-k)."""
        if self.prior_mean is not None:
            jac = self.objective_and_jacobian(x)[1]
            try:
                covariance = np.linalg.inv(jac.T @ jac)
            except np.linalg.LinAlgError:
                return np.full(self.n_free, np.nan)
            return np.sqrt(np.clip(np.diag(covariance), 0, None))
        r, jac = self.residuals_and_jacobian(x)
        dof = self.n_poses - self.n_free
        if dof <= 0:
            return np.full(self.n_free, np.nan)
        scale = np.linalg.norm(jac, axis=0)
        scale[scale == 0] = 1.0
        try:
            cov_scaled = np.linalg.pinv((jac / scale).T @ (jac / scale))
        except np.linalg.LinAlgError:
            return np.full(self.n_free, np.nan)
        variance = float(r @ r) / dof
        return np.sqrt(np.clip(np.diag(cov_scaled), 0, None) * variance) / scale


@dataclass(frozen=True)
class Repeats:
    r"""Rows that measure one pose again (reference visits), weighted as generalised least
    squares with their true covariance. Their residuals share that pose's model error
    (variance s_m^2 = sigma_L^2 - s_v^2, what the model misses at any pose) on top of
    their own reading noise s_v^2, so Sigma = s_v^2 I + s_m^2 1 1^T, and the rows are
    whitened by sigma_L Sigma^(-1/2): their mean scaled by sigma_L / sqrt(s_v^2 + n s_m^2)
    (together they count about as one pose for the kinematics), their deviations from it
    by sigma_L / s_v (they tell the drift apart from the noise of a reading, not of the
    model). s_m = 0 (the model fits as well as the visits repeat) leaves them as they are.
    """

    rows: np.ndarray  # indices into the problem's rows
    noise_mm: float  # s_v: the scatter of the visits about the drift
    length_sigma_mm: float  # sigma_L: the scatter of every pose about the model

    @property
    def gains(self) -> tuple[float, float]:
        """(mean gain, deviation gain)."""
        s_v = max(self.noise_mm, 1e-9)
        s_l = max(self.length_sigma_mm, s_v)
        model_var = s_l**2 - s_v**2
        return s_l / np.sqrt(s_v**2 + self.rows.size * model_var), s_l / s_v

    def apply(self, rows_first: np.ndarray) -> np.ndarray:
        """The whitened residuals (N,) or Jacobian (N, k)."""
        out = np.array(rows_first, float, copy=True)
        block = out[self.rows]
        mean = block.mean(axis=0, keepdims=True)
        mean_gain, deviation_gain = self.gains
        out[self.rows] = mean_gain * mean + deviation_gain * (block - mean)
        return out


class OffsetProblem(Problem):
    r"""`problem` with m extra parameters a entering the cable lengths linearly:

        r(x, a) = L_model(values(x)) + E a - L_measured,      J = [ J_x  E ],

    E (N, m) given per pose (the drift of the cable zero over the collection,
    `station.identify.drift`, fitted jointly with the kinematics). The estimators see
    the free vector [x; a]; `values` and `free` stay those of the kinematics. With a
    prior, a has mean 0 and sigma `offset_sigma`. With `repeats`, the rows re-measuring
    one pose are whitened (`Repeats`); r and J are then those whitened rows.
    """

    def __init__(self, problem: Problem, columns: np.ndarray, offset_sigma: float,
                 measured_mm: np.ndarray | None = None, repeats: Repeats | None = None
                 ) -> None:
        """measured_mm given: the lengths the offsets apply to (default problem's)."""
        self.__dict__.update(problem.__dict__)
        self.columns = np.asarray(columns, float)
        if measured_mm is not None:
            self.measured_mm = np.asarray(measured_mm, float)
        self.repeats = repeats
        m = self.columns.shape[1]
        self.n_kinematic = int(problem.free.size)
        self.prior_sigma = np.r_[problem.prior_sigma, np.full(m, float(offset_sigma))]
        self.unscaled_prior_sigma = self.prior_sigma
        if problem.prior_mean is not None:
            self.prior_mean = np.r_[problem.prior_mean, np.zeros(m)]

    @property
    def n_free(self) -> int:
        return self.n_kinematic + self.columns.shape[1]

    @property
    def names(self) -> list[str]:
        return super().names + [f"offset_{j}" for j in range(self.columns.shape[1])]

    @property
    def x0(self) -> np.ndarray:
        return np.r_[super().x0, np.zeros(self.columns.shape[1])]

    def offsets(self, x: np.ndarray) -> np.ndarray:
        """The offset coefficients a in the free vector [x; a]."""
        return np.asarray(x)[self.n_kinematic:]

    def values(self, x: np.ndarray) -> np.ndarray:
        return super().values(np.asarray(x)[: self.n_kinematic])

    def values_batch(self, xs: np.ndarray) -> np.ndarray:
        return super().values_batch(np.atleast_2d(xs)[:, : self.n_kinematic])

    def _whitened(self, rows_first: np.ndarray) -> np.ndarray:
        return rows_first if self.repeats is None else self.repeats.apply(rows_first)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        return self._whitened(super().residuals(x) + self.columns @ self.offsets(x))

    def residuals_batch(self, xs: np.ndarray) -> np.ndarray:
        xs = np.atleast_2d(xs)
        r = super().residuals_batch(xs) + xs[:, self.n_kinematic:] @ self.columns.T
        return self._whitened(r.T).T

    def residuals_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, jac = super().residuals_and_jacobian(x)
        return (self._whitened(r + self.columns @ self.offsets(x)),
                self._whitened(np.hstack([jac, self.columns])))

    def pose_prediction_batch(self, xs: np.ndarray, pose: int) -> np.ndarray:
        if self.repeats is not None:
            raise NotImplementedError("whitened rows mix poses (the joint fit is SLM or LM)")
        xs = np.atleast_2d(xs)
        shifts = xs[:, self.n_kinematic:] @ self.columns[pose]
        return super().pose_prediction_batch(xs, pose) + shifts


class PopulationCost:
    """The cost of whole populations (PSO, BAS, DE), counting evaluations."""

    def __init__(self, problem: Problem):
        self.problem = problem
        self.n_evaluations = 0

    def residuals(self, xs: np.ndarray) -> np.ndarray:
        xs = np.atleast_2d(xs)
        self.n_evaluations += xs.shape[0]
        return self.problem.residuals_batch(xs)

    def cost(self, xs: np.ndarray) -> np.ndarray:
        """Cost of each row of xs (M,): the sum of squared residuals, or the MAP cost."""
        xs = np.atleast_2d(xs)
        return self.problem.cost_batch(xs, self.residuals(xs))
