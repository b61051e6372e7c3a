r"""Slow drift of the cable zero during a collection, from visits of a reference pose.

A plan made with `station plan --reference-every N` measures its first pose again every N
poses. Every visit sees the same true length, so the visits' readings are

    y_k = c + d(t_k) + e_k,          e_k ~ N(0, sigma^2)

with d the drift of the cable zero (the sensor or the robot warming up) and c the true
length, on the normalised collection time tau in [0, 1] (tau = 0 at the first visit, 1 at
the last). Two families of shapes compete:

- a polynomial of degree 0..MAX_DEGREE in tau;
- a first-order warm-up, d = A (1 - exp(-tau / T)) / (1 - exp(-1 / T)): the step
  response of a first-order thermal system (a body warming towards its working
  temperature, Newton's law of heating), A the drift over the collection; the time
  constant T (in tau) is the best of a geometric grid, WARM_UP_TAU.

A polynomial of low degree follows a warm-up poorly where it bends most, at the start,
and the start is where the cable zero is referred to (below). Visits that are gross
errors (a slipped hook in their block) are weighted out by a biweight IRLS
(`station.identify.robust`) of the richest polynomial. The shape is the one with the
smallest BIC, n log(RSS/n) + p log n (Schwarz 1978; p counts c, the coefficients and T).
The drift counts as found only if that shape is not the constant and the F test of it
against the constant model rejects "no drift" at ALPHA / (the number of shapes it was
picked from), Bonferroni's bound for testing the best of several (the drift is above
the noise); otherwise the lengths are left as measured. Testing the BIC's pick at ALPHA
itself would call a drift found in about 6 % of drift-free collections, not 1 %.

`calibrate` then fits a found drift's shape jointly with the kinematics, on every kept
pose: L_i = f(q_i; theta) + d(t_i), with d(t_first) = 0, so the constant stays in the
cable zero (`DriftFit.columns`, `station.identify.problem.OffsetProblem`): the visits
tie the drift to one configuration, every pose informs its coefficients, and the
visits, which share their pose's model error, are weighted by generalised least squares
(`problem.Repeats`), so a model that fits worse than the visits repeat does not drown
them. A warm-up's time constant is searched on the joint fit's cost.

A found drift is removed from every pose: L_i - (d(t_i) - d(t_first)). A polynomial is
held at its end values outside the visits (it is not extrapolated); a warm-up goes on
rising towards its plateau after the last visit, as it would (a plan's visit at the end
can be left out where the cable would not clear the links). The calibration thus refers
to the sensor as it was at the first reference visit.

The clock is time, or the pose order: a sensor's electronics warm up with time, a robot's
motors and gears with the work done, pose by pose, and the two differ as moves differ in
length. Both are fitted when the poses carry timestamps and the one with the smaller BIC
is kept; without timestamps (an imported session) the pose order is the clock.
"""

from __future__ import annotations

import dataclasses
import enum
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np

from station.identify.robust import irls, weighted_lstsq
from station.model.choices import Loss
from station.model.data import PoseData

MAX_DEGREE = 3
WARM_UP_TAU = np.geomspace(0.02, 5.0, 48)  # the warm-up's time constants tried, in tau
MIN_VISITS = 4  # fewer cannot tell a drift from the noise
ALPHA = 0.01


class DriftStatus(enum.StrEnum):
    """What the reference visits showed (the word in CAL.json `drift.status`)."""

    FOUND = "found"
    BELOW_NOISE = "below_noise"
    NO_REFERENCE = "no_reference"


class DriftClock(enum.StrEnum):
    """The clock a drift is fitted against: session timestamps, or the row order."""

    TIME = "time"
    ROW = "row"

    @property
    def text(self) -> str:
        return "time" if self is DriftClock.TIME else "pose order"

    @property
    def unit(self) -> str:
        """The clock's unit in CAL.json (`t_unit`)."""
        return "s" if self is DriftClock.TIME else "row"


class DriftShape(enum.StrEnum):
    """The drift's shape (module docstring)."""

    POLYNOMIAL = "polynomial"
    WARM_UP = "warm-up"


@dataclass
class DriftFit:
    """The drift found from the reference visits (see the module docstring)."""

    status: DriftStatus
    message: str
    n_visits: int = 0
    rows: np.ndarray = field(default_factory=lambda: np.empty(0, int))  # reference rows
    clock: DriftClock = DriftClock.TIME
    shape: DriftShape = DriftShape.POLYNOMIAL
    degree: int = 0  # of the polynomial; a warm-up has one coefficient, A
    coefficients: np.ndarray = field(default_factory=lambda: np.zeros(1))  # [c, shape's]
    time_constant: float | None = None  # the warm-up's T, in tau
    alternatives: int = 0  # non-constant shapes the F test's pick was made from
    rival: DriftFit | None = None  # a found drift's best shape of the other family
    t_first: float = 0.0
    t_span: float = 1.0
    noise_mm: float | None = None
    p_value: float | None = None
    visits_mm: np.ndarray = field(default_factory=lambda: np.empty(0))  # readings minus first fit
    excluded_visits: np.ndarray = field(default_factory=lambda: np.empty(0, int))

    @property
    def found(self) -> bool:
        return self.status is DriftStatus.FOUND

    def drift_mm(self, clock: np.ndarray) -> np.ndarray:
        """d(t) - d(t_first) at clock values (s or rows): what to subtract (0 unless found).
        Held constant before the first visit, and a polynomial after the last one."""
        clock = np.asarray(clock, float)
        if not self.found:
            return np.zeros_like(clock)
        return self.columns(clock) @ self.coefficients[1:]

    def columns(self, clock: np.ndarray) -> np.ndarray:
        """(N, n) such that d(t) - d(t_first) = columns @ coefficients[1:]: the shape's
        basis at clock values, tau clipped to [0, 1] (a warm-up: to [0, inf))."""
        last = 1.0 if self.time_constant is None else np.inf
        tau = np.clip((np.asarray(clock, float) - self.t_first) / self.t_span, 0.0, last)
        return _design(tau, self.degree, self.time_constant)[:, 1:]

    @property
    def range_mm(self) -> float:
        """Peak-to-peak of the fitted drift over the collection (0 unless found)."""
        if not self.found:
            return 0.0
        d = self.drift_mm(self.t_first + self.t_span * np.linspace(0.0, 1.0, 201))
        return float(d.max() - d.min())

    def to_json(self) -> dict:
        doc = {"status": self.status, "message": self.message, "n_visits": self.n_visits}
        if self.n_visits:
            doc.update({
                "reference_rows": [int(i) for i in self.rows],
                "clock": self.clock,
                "shape": self.shape,
                "degree": self.degree,
                "coefficients_mm": [float(v) for v in self.coefficients],
                "coefficients_in": COEFFICIENTS_IN[self.shape],
                "t_first": self.t_first,
                "t_span": self.t_span,
                "t_unit": self.clock.unit,
                "noise_mm": self.noise_mm,
                "p_value": self.p_value,
                "alpha": ALPHA,
                "shapes_tested": self.alternatives,
                "range_mm": self.range_mm,
                "end_mm": float(self.drift_mm(np.array([self.t_first + self.t_span]))[0]),
                "excluded_visits": [int(i) for i in self.excluded_visits],
            })
            if self.time_constant is not None:
                doc["time_constant_tau"] = self.time_constant
                doc["time_constant"] = self.time_constant * self.t_span
        return doc


COEFFICIENTS_IN = {
    DriftShape.POLYNOMIAL: "tau = (t - t_first) / t_span, rising powers",
    DriftShape.WARM_UP: "[c, A]: c + A (1 - exp(-tau / T)) / (1 - exp(-1 / T)), "
               "tau = (t - t_first) / t_span, T = time_constant_tau",
}


def _design(tau: np.ndarray, degree: int, time_constant: float | None = None) -> np.ndarray:
    """[1, shape columns] at tau: rising powers to `degree`, or the warm-up's step response."""
    if time_constant is None:
        return np.vander(tau, degree + 1, increasing=True)
    step = -np.expm1(-tau / time_constant) / -np.expm1(-1.0 / time_constant)
    return np.column_stack([np.ones_like(tau), step])


def fit_drift(clock: np.ndarray | None, length_mm: np.ndarray, reference: np.ndarray | None
              ) -> DriftFit:
    """The drift of the cable zero from the reference rows (bool mask or None) of a
    collection, with `clock` the pose times (s, NaN unknown) or None."""
    length_mm = np.asarray(length_mm, float)
    rows = np.empty(0, int) if reference is None else np.flatnonzero(np.asarray(reference, bool))
    if rows.size == 0:
        return DriftFit(DriftStatus.NO_REFERENCE, "no reference-pose visits: the drift during the "
                        "collection could not be estimated (plan with --reference-every N)")
    if rows.size < MIN_VISITS:
        return DriftFit(DriftStatus.NO_REFERENCE, f"only {rows.size} reference-pose visits: "
                        f"the drift could not be estimated (need {MIN_VISITS})", rows.size, rows)
    times = None if clock is None else np.asarray(clock, float)
    candidates = [_fit_on_clock(rows.astype(float), length_mm[rows], rows, DriftClock.ROW)]
    if times is not None and np.all(np.isfinite(times[rows])):
        timed = _fit_on_clock(times[rows], length_mm[rows], rows, DriftClock.TIME)
        candidates.insert(0, timed)
    best, _ = min(candidates, key=lambda fit_and_bic: fit_and_bic[1])
    return best


def _fit_on_clock(t: np.ndarray, y: np.ndarray, rows: np.ndarray,
                  clock_kind: DriftClock) -> tuple[DriftFit, float]:
    """The drift against one clock, and the BIC of its chosen shape."""
    t_first, t_span = float(t[0]), float(t[-1] - t[0]) or 1.0
    tau = (t - t_first) / t_span
    n = rows.size
    top = max(min(MAX_DEGREE, n - 3), 0)  # the F test keeps >= 2 degrees of freedom

    # robust fit of the richest polynomial, to find visits that are gross errors
    design = _design(tau, top)
    start = y - design @ weighted_lstsq(design, y, np.ones(n))
    robust = irls(lambda w, _: y - design @ weighted_lstsq(design, y, w), start, Loss.TUKEY,
                  n_parameters=top + 1)
    keep = np.ones(n, bool)
    keep[robust.outliers] = False
    if keep.sum() < MIN_VISITS:
        keep[:] = True
    tk, yk, m = tau[keep], y[keep], int(keep.sum())
    top = max(min(top, m - 3), 0)
    candidates = [_candidate(tk, yk, degree, None) for degree in range(top + 1)]
    if m - 3 >= 2:  # c, A and T leave the F test >= 2 degrees of freedom
        candidates.append(_warm_up(tk, yk))
    constant = candidates[0]
    best = min(candidates, key=lambda c: c.bic)
    dof = m - best.n_parameters
    noise = float(np.sqrt(best.rss / dof)) if dof > 0 else None
    p_value = None
    if best.n_parameters > 1 and dof > 0:
        import scipy.stats  # only here: its import is slow, most fits never get here

        f = ((constant.rss - best.rss) / (best.n_parameters - 1)) / (best.rss / dof)
        p_value = float(scipy.stats.f.sf(f, best.n_parameters - 1, dof))
    alternatives = len(candidates) - 1  # Bonferroni: the shape was picked among these
    found = p_value is not None and p_value < ALPHA / alternatives
    common = dict(n_visits=n, rows=rows, clock=clock_kind, t_first=t_first, t_span=t_span,
                  noise_mm=noise, p_value=p_value, alternatives=alternatives,
                  visits_mm=y - constant.coefficients[0],
                  excluded_visits=rows[~keep])
    if not found:
        noise_text = "n/a" if noise is None else f"{noise:.4f} mm"
        return DriftFit(DriftStatus.BELOW_NOISE, f"{n} reference-pose visits: no drift above "
                        f"the noise ({noise_text})", degree=0, coefficients=constant.coefficients,
                        **common), constant.bic

    def found_fit(candidate: Candidate) -> DriftFit:
        fit = DriftFit(DriftStatus.FOUND, "", shape=candidate.shape, degree=candidate.degree,
                       coefficients=candidate.coefficients,
                       time_constant=candidate.time_constant, **common)
        fit.message = _found_message(fit)
        return fit

    fit = found_fit(best)
    # the best of the other family, for the joint fit to weigh with every pose
    others = [c for c in candidates[1:] if c.shape != best.shape]
    if others:
        fit.rival = found_fit(min(others, key=lambda c: c.bic))
    return fit, best.bic


class Candidate(NamedTuple):
    """One shape fitted to the visits: its BIC, parameters (c, the coefficients and a
    warm-up's T), degree, time constant (None: a polynomial), coefficients and RSS."""

    bic: float
    n_parameters: int
    degree: int
    time_constant: float | None
    coefficients: np.ndarray
    rss: float

    @property
    def shape(self) -> DriftShape:
        return DriftShape.POLYNOMIAL if self.time_constant is None else DriftShape.WARM_UP


def _candidate(tau: np.ndarray, y: np.ndarray, degree: int, time_constant: float | None
               ) -> Candidate:
    """One shape fitted to the visits (`Candidate`)."""
    design = _design(tau, degree, time_constant)
    b = weighted_lstsq(design, y, np.ones(y.size))
    rss = max(float(np.sum((y - design @ b) ** 2)), 1e-18)
    n_parameters = design.shape[1] + (time_constant is not None)
    return Candidate(y.size * np.log(rss / y.size) + n_parameters * np.log(y.size),
                     n_parameters, degree, time_constant, b, rss)


def _warm_up(tau: np.ndarray, y: np.ndarray) -> Candidate:
    """The warm-up candidate: the best T of the grid WARM_UP_TAU, then refined between its
    neighbours (bounded Brent on log T)."""
    on_grid = [_candidate(tau, y, 1, T) for T in WARM_UP_TAU]
    k = int(np.argmin([c.bic for c in on_grid]))
    if 0 < k < WARM_UP_TAU.size - 1:
        import scipy.optimize  # only here: a drift worth a warm-up is being fitted

        bounds = (np.log(WARM_UP_TAU[k - 1]), np.log(WARM_UP_TAU[k + 1]))
        best = scipy.optimize.minimize_scalar(
            lambda log_t: _candidate(tau, y, 1, float(np.exp(log_t))).rss, bounds=bounds,
            method="bounded", options={"xatol": 1e-3})
        return _candidate(tau, y, 1, float(np.exp(best.x)))
    return on_grid[k]


def _found_message(fit: DriftFit) -> str:
    if fit.shape is DriftShape.WARM_UP:
        unit = "s" if fit.clock is DriftClock.TIME else "poses"
        how = (f"first-order warm-up in {fit.clock.text}, time constant "
               f"{fit.time_constant * fit.t_span:.4g} {unit}")  # type: ignore[operator]
    else:
        how = f"degree {fit.degree} in {fit.clock.text}"
    return (f"{fit.n_visits} reference-pose visits: cable-zero drift of {fit.range_mm:.3f} mm "
            f"over the collection ({how}, noise {fit.noise_mm:.4f} mm, p = {fit.p_value:.2g})"
            f", removed")


def remove_drift(data: PoseData) -> tuple[PoseData, DriftFit]:
    """The poses with the drift found from their reference visits removed (unchanged when
    none is found), and the fit."""
    found = fit_drift(data.time_s, data.length_mm, data.reference)
    if not found.found:
        return data, found
    return corrected(data, found), found


def apply_recorded(data: PoseData, doc: dict | None) -> PoseData:
    """The poses with a calibration's recorded drift (its CAL.json `drift`) removed, as
    `calibrate` removed it: to compare the calibration with the session it came from."""
    status = DriftStatus(doc.get("status", DriftStatus.NO_REFERENCE)) if doc else None
    if status is not DriftStatus.FOUND:
        return data
    time_constant = doc.get("time_constant_tau")
    fit = DriftFit(DriftStatus.FOUND, str(doc.get("message", "")), int(doc["n_visits"]),
                   clock=DriftClock(doc["clock"]),
                   shape=DriftShape(doc.get("shape", DriftShape.POLYNOMIAL)),
                   degree=int(doc["degree"]),
                   coefficients=np.asarray(doc["coefficients_mm"], float),
                   time_constant=None if time_constant is None else float(time_constant),
                   t_first=float(doc["t_first"]), t_span=float(doc["t_span"]))
    if fit.clock is DriftClock.TIME and data.time_s is None:
        return data
    return corrected(data, fit)


def clock_of(data: PoseData, fit: DriftFit) -> np.ndarray:
    """The clock values of `data`'s poses on `fit`'s clock (s, or the row number)."""
    if fit.clock is DriftClock.TIME:
        return np.asarray(data.time_s, float)
    return np.arange(data.n_poses, dtype=float)


def with_shape(fit: DriftFit, shape_mm: np.ndarray) -> DriftFit:
    """`fit` with its shape's coefficients (`coefficients[1:]`) replaced: the joint fit's."""
    refit = dataclasses.replace(fit, coefficients=np.r_[fit.coefficients[:1],
                                                        np.asarray(shape_mm, float)])
    refit.message = _found_message(refit)
    return refit


def corrected(data: PoseData, fit: DriftFit) -> PoseData:
    """The poses with `fit`'s drift removed."""
    return dataclasses.replace(data, length_mm=data.length_mm - fit.drift_mm(clock_of(data, fit)))
