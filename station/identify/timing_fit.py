r"""Identify the clock offset and the sensor's lag with the kinematics (a flying collection).

The kinematic problem (`station.identify.problem`) gets two more parameters, the clock
offset o and the drawstring's lag tau (`station.model.flight_timing`), in a forward model of
each reading: the model's cable length at every EGM sample, L_j(x) = L_model(q_j; x),
placed on the host's clock at t_c,j - o, is lagged as the drum lags it and read at the
reading's stamp,

    yhat_k(x, o, tau) = [ F_tau * L(x) ](t_k),       r_k = yhat_k - y_k,

F_tau the first-order lag (exact for a piecewise-linear input on a 1 ms grid,
`station.model.flight_timing.first_order_lag`; the samples joined by a cubic spline). F is
linear, so J_x = F_tau * J_L; the offset's and the lag's columns are central differences
(`OFFSET_STEP_MS`, `LAG_STEP_MS`). The cable-length sigma of the MAP problem is the
scatter of the readings about the answer (a first solve, then a second from there). No
derivative of the noisy readings enters. To first
order a lag is a delay and o and tau trade; they part through the length's curvature
(y = L(t - tau) + tau^2/2 d2L/dt2 + ...), which the moves' accelerations show (Furgale
et al. 2013 identify a camera-IMU offset so). `TimingProblem` is that problem;
Levenberg-Marquardt (`station.identify.methods.lm`) solves it, and the sigmas are the Laplace
posterior's (J_f^T J_f)^-1 as for any MAP problem here (the offset's and the lag's
include their correlation). o and tau have a weak prior (sigma `TIMING_PRIOR_MS`).
The readings used are fixed before each solve (inside the stream, below the sensor's rated
speed), so every evaluation sees the same rows. Where the collection kept each reading's
reply instant (`Readings.reply_s`), the first solve's residuals also tell the readings
the device sampled later than their stamps (`late_samples`: a late host or line, seen
as a residual against the cable's motion that a delay inside the exchange explains);
those are left out of the second solve and counted, and the noise and jitter that weigh
the rest come from the residuals' core (`robust_jitter_ms`), which a few late samples do
not set. A stream with gaps (a restarted path, lost
feedback) is fitted piece by piece (`station.model.flight_timing.stream_pieces`): the filter
starts at rest at each piece's start, and readings `MARGIN_S` from a piece's ends are
left out, which its settling cannot reach.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.interpolate
import scipy.signal

from station.identify.methods.lm import estimate
from station.identify.problem import Problem
from station.model.data import PoseData
from station.model.flight_timing import (
    JointStream,
    Pairing,
    Readings,
    cable_speed_mm_s,
    inside_stream,
    late_samples,
    motion_signs_at,
    piece_of,
    reading_weights,
    robust_jitter_ms,
    stream_at,
    stream_pieces,
    stream_rates_at,
)
from station.model.flight_timing import jitter_ms as estimate_jitter_ms

TIMING_PRIOR_MS = 1000.0  # prior sigma of the offset and the lag: uninformative
OFFSET_STEP_MS = 0.5  # central difference steps of the timing columns
LAG_STEP_MS = 0.5
GRID_S = 1e-3  # the lag filter's grid
MARGIN_S = 0.2  # readings kept this far inside the stream (room for the offset to move)
START_LAG_MS = 10.0  # where the lag starts: a drawstring's drum and spring
LATE_PASSES = 2  # solves that look for late samples (at the first answer, then the weighted)


def lagged_at(host_s: np.ndarray, values: np.ndarray, lag_ms: float, at_s: np.ndarray
              ) -> np.ndarray:
    """F_tau of samples (M,) or (M, k) at host times host_s, read at at_s (module doc)."""
    grid = np.arange(host_s[0], host_s[-1], GRID_S)
    u = scipy.interpolate.CubicSpline(host_s, values, axis=0)(grid)
    if lag_ms > 0:
        num, den, _ = scipy.signal.cont2discrete(([1.0], [lag_ms * 1e-3, 1.0]), GRID_S,
                                                 method="foh")
        b, a = np.ravel(num), np.ravel(den)
        zi = scipy.signal.lfilter_zi(b, a)
        zi = zi[:, None] * u[:1] if u.ndim == 2 else zi * u[0]
        u, _ = scipy.signal.lfilter(b, a, u, axis=0, zi=zi)
    return scipy.interpolate.interp1d(grid, u, axis=0, assume_sorted=True)(at_s)


class TimingProblem(Problem):
    """`problem` with the offset o and lag tau (ms) appended to its free vector (module
    docstring); `fixed_offset_ms` given: o held there, only tau appended."""

    def __init__(self, problem: Problem, stream: JointStream, readings: Readings,
                 rows: np.ndarray, start_ms: tuple[float, float],
                 fixed_offset_ms: float | None = None) -> None:
        self.__dict__.update(problem.__dict__)
        self.stream, self.readings = stream, readings
        self.rows = np.asarray(rows, int)
        self.fixed_offset_ms = fixed_offset_ms
        self.n_kinematic = int(problem.free.size)
        m = 1 if fixed_offset_ms is not None else 2
        self.start_ms = np.asarray(start_ms, float)[2 - m:]
        self.prior_sigma = np.r_[problem.prior_sigma, np.full(m, TIMING_PRIOR_MS)]
        self.unscaled_prior_sigma = self.prior_sigma
        if problem.prior_mean is not None:
            self.prior_mean = np.r_[problem.prior_mean, self.start_ms]
        # the stream's samples as poses of the model: each joint's direction of motion (the
        # lost motion), the cable about as long as the readings say (its spring's pull)
        offset0 = float(start_ms[0] if fixed_offset_ms is None else fixed_offset_ms)
        host = stream.time_s - offset0 * 1e-3
        speed, accel = stream_rates_at(stream, stream.time_s)
        samples = PoseData(stream.joints_deg,
                           np.interp(host, readings.time_s, readings.length_mm),
                           stream.flange_mm,
                           approach=motion_signs_at(stream, stream.time_s),
                           speed_deg_s=speed, accel_deg_s2=accel)
        self.stream_model = problem.model.for_data(samples)
        self.at_s = readings.time_s[self.rows]
        # each reading's piece of the stream: the lag filter runs over each piece alone
        where = piece_of(stream, self.at_s + offset0 * 1e-3)
        self.pieces = [(piece, np.flatnonzero(where == k))
                       for k, piece in enumerate(stream_pieces(stream))]
        self.measured_mm = readings.length_mm[self.rows]
        self.root_weight = None  # `with_weights`

    @property
    def n_timing(self) -> int:
        return self.start_ms.size

    @property
    def n_free(self) -> int:
        return self.n_kinematic + self.n_timing

    @property
    def names(self) -> list[str]:
        return super().names + (["lag_ms"] if self.n_timing == 1 else ["offset_ms", "lag_ms"])

    @property
    def x0(self) -> np.ndarray:
        return np.r_[super().x0, self.start_ms]

    def timing_ms(self, x: np.ndarray) -> tuple[float, float]:
        """(offset, lag) in ms at the free vector x."""
        t = np.asarray(x)[self.n_kinematic:]
        if self.n_timing == 1:
            return float(self.fixed_offset_ms), float(t[0])
        return float(t[0]), float(t[1])

    def values(self, x: np.ndarray) -> np.ndarray:
        return super().values(np.asarray(x)[: self.n_kinematic])

    def _host_s(self, offset_ms: float) -> np.ndarray:
        return self.stream.time_s - offset_ms * 1e-3

    def _lagged(self, host_s: np.ndarray, values: np.ndarray, lag_ms: float) -> np.ndarray:
        """`lagged_at` over each piece of the stream, read at the readings of that piece."""
        out = np.empty((self.at_s.size, *np.shape(values)[1:]))
        for piece, rows in self.pieces:
            if rows.size:
                out[rows] = lagged_at(host_s[piece], values[piece], lag_ms, self.at_s[rows])
        return out

    def predicted_readings(self, values: np.ndarray, offset_ms: float, lag_ms: float
                           ) -> np.ndarray:
        return self._lagged(self._host_s(offset_ms), self.stream_model.predict(values), lag_ms)

    def residuals(self, x: np.ndarray) -> np.ndarray:
        offset, lag = self.timing_ms(x)
        return self._weigh(self.predicted_readings(self.values(x), offset, lag)
                           - self.measured_mm)

    def residuals_batch(self, xs: np.ndarray) -> np.ndarray:
        return np.vstack([self.residuals(x) for x in np.atleast_2d(xs)])

    def residuals_and_jacobian(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        offset, lag = self.timing_ms(x)
        values = self.values(x)
        length, jac = self.stream_model.predict_and_jacobian(values)
        host = self._host_s(offset)
        both = self._lagged(host, np.column_stack([length, jac[:, self.free]]), lag)
        r = both[:, 0] - self.measured_mm
        columns = [both[:, 1:]]
        if self.n_timing == 2:
            h = OFFSET_STEP_MS
            ahead = self._lagged(host - h * 1e-3, length, lag)
            behind = self._lagged(host + h * 1e-3, length, lag)
            columns.append(((ahead - behind) / (2 * h))[:, None])
        h = LAG_STEP_MS
        more = self._lagged(host, length, lag + h)
        less = self._lagged(host, length, max(lag - h, 0.0))
        columns.append(((more - less) / (lag + h - max(lag - h, 0.0)))[:, None])
        jac = np.hstack(columns)
        if self.root_weight is not None:
            jac = self.root_weight[:, None] * jac
        return self._weigh(r), jac

    def raw_residuals(self, x: np.ndarray) -> np.ndarray:
        """The readings' residuals at x (mm), unweighted."""
        offset, lag = self.timing_ms(x)
        return self.predicted_readings(self.values(x), offset, lag) - self.measured_mm

    def with_weights(self, weights: np.ndarray) -> TimingProblem:
        """The same problem with each reading's residual scaled by sqrt(weights)."""
        other = type(self).__new__(type(self))
        other.__dict__.update(self.__dict__)
        other.root_weight = np.sqrt(np.asarray(weights, float))
        return other

    def corrected_lengths(self, x: np.ndarray) -> np.ndarray:
        """Each reading with the lag the model sees there removed: y_k + L(t_k) - yhat_k."""
        offset, lag = self.timing_ms(x)
        values = self.values(x)
        host = self._host_s(offset)
        length = self.stream_model.predict(values)
        return self.measured_mm + (self._lagged(host, length, 0.0)
                                   - self._lagged(host, length, lag))

    def pose_prediction_batch(self, xs: np.ndarray, pose: int) -> np.ndarray:
        raise NotImplementedError("the timing problem is solved by LM")


@dataclass(frozen=True)
class TimingFit:
    """The identified timing and the pairing it gives."""

    offset_ms: float
    offset_sigma_ms: float  # nan: held
    lag_ms: float
    lag_sigma_ms: float
    jitter_ms: float
    readings_used: int
    readings_dropped: int  # faster than the sensor's rated speed
    readings_outside: int  # outside the joint stream
    pairing: Pairing
    offset_identified: bool = True
    readings_late: int = 0  # sampled later than their stamps (`late_samples`), left out

    def to_json(self) -> dict:
        return {"offset_ms": self.offset_ms,
                "offset_sigma_ms": self.offset_sigma_ms if self.offset_identified else None,
                "offset_identified": self.offset_identified,
                "lag_ms": self.lag_ms, "lag_sigma_ms": self.lag_sigma_ms,
                "jitter_ms": self.jitter_ms, "readings_used": self.readings_used,
                "readings_dropped": self.readings_dropped,
                "readings_outside_stream": self.readings_outside,
                "readings_late_samples": self.readings_late}


def readings_to_use(stream: JointStream, readings: Readings, speed_mm_s: np.ndarray,
                    max_speed_mm_s: float | None) -> tuple[np.ndarray, int, int]:
    """(rows, dropped as too fast, outside the stream): the readings an identification uses."""
    inside = inside_stream(stream, readings, 0.0, MARGIN_S)
    fast = (np.zeros(inside.shape, bool) if max_speed_mm_s is None
            else np.abs(speed_mm_s) > max_speed_mm_s)
    rows = np.flatnonzero(inside & ~fast)
    return rows, int(np.count_nonzero(fast & inside)), int(np.count_nonzero(~inside))


def fit_timing(problem_of, stream: JointStream, readings: Readings, *,
               max_speed_mm_s: float | None = None,
               start_ms: tuple[float, float] = (0.0, START_LAG_MS),
               identify_offset: bool = True, weigh: bool = True, source: str = "") -> TimingFit:
    """Identify (offset, lag) with the kinematics (module docstring). `problem_of(data)`
    makes the kinematic problem for paired pose data (e.g.
    `station.identify.calibrate.identification_problem` with the run's settings); without
    `identify_offset` the offset stays at start_ms[0] (the clocks taken as given). The
    pairing returned has each reading's joints at its time + o and its length with the
    lag removed (`TimingProblem.corrected_lengths`) and, with `weigh`, each reading's
    weight for its speed (`station.model.flight_timing.reading_weights`)."""
    speed = cable_speed_mm_s(readings)
    rows, dropped, outside = readings_to_use(stream, readings, speed, max_speed_mm_s)
    if rows.size < 50:
        raise ValueError(f"only {rows.size} readings usable (at most the sensor's speed, "
                         f"inside the joint stream): too few to identify")
    offset0, lag0 = (float(v) for v in start_ms)
    t_c = readings.time_s[rows] + offset0 * 1e-3
    joints, flange = stream_at(stream, t_c)
    joint_speed, joint_accel = stream_rates_at(stream, t_c)
    start = PoseData(joints, readings.length_mm[rows], flange, source=source,
                     time_s=readings.time_s[rows], approach=motion_signs_at(stream, t_c),
                     speed_deg_s=joint_speed, accel_deg_s2=joint_accel)
    problem = problem_of(start)
    timing = TimingProblem(problem, stream, readings, rows, (offset0, lag0),
                           None if identify_offset else offset0)
    result = estimate(timing, timing.x0)
    # the start's cable sigma saw the unmodelled lag and offset; at the answer the scatter
    # tells the noise and the jitter apart (`jitter_ms`): weigh each reading by its
    # variance (`reading_weights`, sigma_L the noise of a still reading) and solve again;
    # where the exchanges are known, without the readings sampled later than their
    # stamps (`late_samples`), looked for again at the weighted answer
    scatter = float(np.sqrt(np.mean(result.residuals_mm**2)))
    late = np.zeros(0, int)
    if readings.reply_s is None:
        jitter, noise = estimate_jitter_ms(result.residuals_mm, speed[rows])
    else:
        jitter, noise = robust_jitter_ms(result.residuals_mm, speed[rows])
    for _ in range(LATE_PASSES if readings.reply_s is not None else 1):
        if readings.reply_s is not None:
            raw = timing.raw_residuals(result.x)
            window_s = readings.reply_s[rows] - readings.time_s[rows]
            flagged = late_samples(raw, speed[rows], window_s)
            if not flagged.any() and late.size:
                break  # nothing more left out: the weighted answer stands
            if flagged.any() and rows.size - flagged.sum() >= 50:
                late = np.r_[late, rows[flagged]]
                rows = rows[~flagged]
                timing = TimingProblem(problem, stream, readings, rows, (offset0, lag0),
                                       None if identify_offset else offset0)
                jitter, noise = robust_jitter_ms(raw[~flagged], speed[rows])  # of those kept
        weights = reading_weights(speed[rows], noise, jitter) if weigh else np.ones(rows.size)
        sigma_mm = noise if weigh and noise > 0 else scatter
        if timing.has_prior and sigma_mm > 0:
            timing = timing.with_length_sigma(sigma_mm).with_weights(weights)
            result = estimate(timing, result.x)
        elif late.size:  # the rows changed: solved again on those kept
            result = estimate(timing, result.x)
    sigma = timing.sigma(result.x)
    offset, lag = timing.timing_ms(result.x)
    offset_sigma = float(sigma[-2]) if identify_offset else float("nan")
    t_c = readings.time_s[rows] + offset * 1e-3
    joints, flange = stream_at(stream, t_c)
    joint_speed, joint_accel = stream_rates_at(stream, t_c)
    data = PoseData(joints, timing.corrected_lengths(result.x), flange, source=source,
                    time_s=readings.time_s[rows], weight=weights if weigh else None,
                    approach=motion_signs_at(stream, t_c), speed_deg_s=joint_speed,
                    accel_deg_s2=joint_accel)
    pairing = Pairing(data, rows, speed, dropped, outside)
    return TimingFit(offset, offset_sigma, lag, float(sigma[-1]), jitter, int(rows.size),
                     dropped, outside, pairing, identify_offset, int(late.size))
