r"""Time and dynamics of a flying collection: two clocks, a lagging sensor, paired readings.

A flying collection has two streams. EGM feedback gives the joints (and the controller's
flange position) stamped with the controller's clock t_c; the indicator gives cable
lengths stamped with the host's clock t_h. The clocks differ by an offset o,

    t_c = t_h + o,

and the drawstring (drum, spring, cable) answers as a first-order lag of time constant
tau: with L(t) the true length at host time t, the reading y obeys tau dy/dt + y = L, so

    L(t_k) = y(t_k) + tau dy/dt(t_k)                               (exact)

A reading k at host time t_k is paired with the joints interpolated at t_k + o (a cubic
spline through the stream, scipy.interpolate.CubicSpline) and with the length y_k +
tau dy/dt(t_k), the derivative from a cubic Savitzky-Golay filter of the readings
(`cable_speed_mm_s`). To first order
a lag is a delay, so o and tau trade; they part through the curvature of L:
y(t) = L(t - tau) + tau^2/2 d2L/dt2 + O(tau^3), which a path with varied accelerations
shows (Furgale et al. 2013 identify a camera-IMU clock offset the same way, from motion).

A reading whose cable speed |dy/dt| exceeds the sensor's rated maximum is dropped (the
drum slips or the spring cannot keep the cable taut), and counted.

Sampling-time jitter (s_j, each reading's true time scattered about its stamp) adds
s_j^2 (dy/dt)^2 to a residual's variance: `jitter_ms` regresses the squared residuals on
the squared cable speed. A reading's weight in the fit is then its inverse variance
relative to a still reading's, w = s_n^2 / (s_n^2 + s_j^2 (dy/dt)^2) (`reading_weights`;
weighted least squares, e.g. Bjorck 1996 ch. 4.4): at 600 mm/s and 0.2 ms of jitter a
reading scatters 0.12 mm against 0.02 mm of noise, and counts 1/37 of a still one.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.interpolate  # and scipy.signal, scipy.ndimage: loaded on first use (scipy is lazy)

from station.model.data import PoseData

MIN_STREAM_SAMPLES = 4
STREAM_GAP_S = 0.1  # a longer gap between EGM samples parts the stream (a restarted path,
# feedback lost): nothing is interpolated or lagged across it
SPEED_WINDOW_S = 0.03  # the cable-speed filter: ~7 readings, short against a move's corners


@dataclass(frozen=True)
class JointStream:
    """EGM feedback: (M,) controller-clock times, s; (M, 6) joints, deg; (M, 3) the
    controller's flange position, mm, or None."""

    time_s: np.ndarray
    joints_deg: np.ndarray
    flange_mm: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.time_s, float)
        if t.ndim != 1 or t.size < MIN_STREAM_SAMPLES:
            raise ValueError(f"a joint stream needs at least {MIN_STREAM_SAMPLES} samples")
        if not np.all(np.diff(t) > 0):
            raise ValueError("a joint stream's times must increase strictly")
        if np.shape(self.joints_deg) != (t.size, 6):
            raise ValueError(f"joints_deg must be ({t.size}, 6), got {np.shape(self.joints_deg)}")


@dataclass(frozen=True)
class Readings:
    """Indicator readings: (N,) host-clock times, s; (N,) cable lengths, mm; and, where
    the collection kept them, (N,) the host-clock instants each reading's reply started
    on the line, s (NaN where unknown): the device measured between its request's
    arrival (`time_s`) and then."""

    time_s: np.ndarray
    length_mm: np.ndarray
    reply_s: np.ndarray | None = None

    def __post_init__(self) -> None:
        t = np.asarray(self.time_s, float)
        if t.ndim != 1 or np.shape(self.length_mm) != t.shape:
            raise ValueError("readings need as many lengths as times")
        if self.reply_s is not None and np.shape(self.reply_s) != t.shape:
            raise ValueError("readings need as many reply instants as times")
        if not np.all(np.diff(t) > 0):
            raise ValueError("readings' times must increase strictly")

    def take(self, rows: np.ndarray) -> Readings:
        """The readings at `rows` (indices or a mask), in order."""
        reply = None if self.reply_s is None else np.asarray(self.reply_s)[rows]
        return Readings(np.asarray(self.time_s)[rows], np.asarray(self.length_mm)[rows],
                        reply)


def cable_speed_mm_s(readings: Readings, window_s: float = SPEED_WINDOW_S) -> np.ndarray:
    """dy/dt at each reading, mm/s: the readings resampled onto a uniform grid at their
    median interval, differentiated by a cubic Savitzky-Golay filter over `window_s`
    (scipy.signal.savgol_filter; Savitzky & Golay 1964), read back at each reading."""
    t = np.asarray(readings.time_s, float)
    step = float(np.median(np.diff(t)))
    grid = np.arange(t[0], t[-1] + 0.5 * step, step)
    y = np.interp(grid, t, readings.length_mm)
    window = max(5, int(round(window_s / step)) | 1)
    if window > grid.size:
        window = grid.size if grid.size % 2 else grid.size - 1
    if window < 5:
        raise ValueError("too few readings to tell the cable's speed")
    speed = scipy.signal.savgol_filter(y, window, 3, deriv=1, delta=step, mode="interp")
    return np.interp(t, grid, speed)


def stream_pieces(stream: JointStream) -> list[slice]:
    """The stream's unbroken pieces: runs of samples no more than `STREAM_GAP_S` apart
    (pieces of fewer than `MIN_STREAM_SAMPLES` left out)."""
    t = np.asarray(stream.time_s, float)
    bounds = np.r_[0, np.flatnonzero(np.diff(t) > STREAM_GAP_S) + 1, t.size]
    return [slice(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True)
            if b - a >= MIN_STREAM_SAMPLES]


def piece_of(stream: JointStream, controller_time_s: np.ndarray, margin_s: float = 0.0
             ) -> np.ndarray:
    """(N,) int: the piece (`stream_pieces`) each controller time lies in, at least
    margin_s inside it; -1 for none."""
    t = np.atleast_1d(np.asarray(controller_time_s, float))
    out = np.full(t.shape, -1)
    for k, piece in enumerate(stream_pieces(stream)):
        start, end = stream.time_s[piece][[0, -1]]
        out[(t >= start + margin_s) & (t <= end - margin_s)] = k
    return out


def inside_stream(stream: JointStream, readings: Readings, offset_ms: float,
                  margin_s: float = 0.0) -> np.ndarray:
    """(N,) bool: the readings whose paired controller time lies inside a piece of the
    stream (`stream_pieces`), at least margin_s from its ends."""
    return piece_of(stream, readings.time_s + offset_ms * 1e-3, margin_s) >= 0


def stream_at(stream: JointStream, controller_time_s: np.ndarray
              ) -> tuple[np.ndarray, np.ndarray | None]:
    """Joints (N, 6) and flange (N, 3) or None interpolated at controller times (a cubic
    spline through each piece of the stream, not extrapolated: times outside every piece
    are NaN)."""
    t = np.atleast_1d(np.asarray(controller_time_s, float))
    where = piece_of(stream, t)
    pieces = stream_pieces(stream)
    joints = np.full((t.size, 6), np.nan)
    flange = None if stream.flange_mm is None else np.full((t.size, 3), np.nan)
    for k, piece in enumerate(pieces):
        rows = where == k
        if not rows.any():
            continue
        joints[rows] = scipy.interpolate.CubicSpline(stream.time_s[piece],
                                                     stream.joints_deg[piece])(t[rows])
        if flange is not None:
            flange[rows] = scipy.interpolate.CubicSpline(stream.time_s[piece],
                                                         stream.flange_mm[piece])(t[rows])
    return joints, flange


RATE_WINDOW_S = 0.06  # the joints' speed and acceleration filter: 15 EGM samples at 250 Hz


def stream_rates_at(stream: JointStream, controller_time_s: np.ndarray,
                    window_s: float = RATE_WINDOW_S) -> tuple[np.ndarray, np.ndarray]:
    """(speed deg/s, acceleration deg/s^2), (N, 6) each, of the joints at controller times:
    cubic Savitzky-Golay derivatives over `window_s` of each piece of the stream
    (scipy.signal.savgol_filter, the samples taken as evenly spaced at their median
    interval), interpolated; zeros outside every piece."""
    t = np.atleast_1d(np.asarray(controller_time_s, float))
    where = piece_of(stream, t)
    speed, accel = np.zeros((t.size, 6)), np.zeros((t.size, 6))
    for k, piece in enumerate(stream_pieces(stream)):
        rows = where == k
        if not rows.any():
            continue
        times, q = stream.time_s[piece], stream.joints_deg[piece]
        step = float(np.median(np.diff(times)))
        window = min(max(5, int(round(window_s / step)) | 1), q.shape[0] - (q.shape[0] + 1) % 2)
        if window < 5:
            continue
        for order, out in ((1, speed), (2, accel)):
            rate = scipy.signal.savgol_filter(q, window, 3, deriv=order, delta=step, axis=0,
                                              mode="interp")
            out[rows] = np.column_stack([np.interp(t[rows], times, rate[:, j])
                                         for j in range(6)])
    return speed, accel


def motion_signs_at(stream: JointStream, controller_time_s: np.ndarray) -> np.ndarray:
    """(N, 6) +-1: the direction each joint moves in at each controller time, from the
    stream's rounded joints. Rounding is monotone, so a joint's rounded samples step only
    in its direction of motion; a reversal lies between its last step one way and its
    first step back, and is placed midway (each time takes the sign of the joint's
    nearest step in time). A joint that never steps: +1 (approached from below)."""
    t = np.atleast_1d(np.asarray(controller_time_s, float))
    q = np.asarray(stream.joints_deg, float)
    stamps = np.asarray(stream.time_s, float)
    signs = np.ones((t.size, q.shape[1]))
    for j in range(q.shape[1]):
        step = np.diff(q[:, j])
        moved = np.flatnonzero(step != 0.0)
        if moved.size == 0:
            continue
        at = 0.5 * (stamps[moved] + stamps[moved + 1])
        k = np.clip(np.searchsorted(at, t), 1, max(at.size - 1, 1))
        k = np.minimum(k, at.size - 1)
        before = np.maximum(k - 1, 0)
        nearest = np.where(np.abs(t - at[before]) <= np.abs(at[k] - t), before, k)
        signs[:, j] = np.sign(step[moved])[nearest]
    return signs


def lag_corrected_mm(length_mm: np.ndarray, speed_mm_s: np.ndarray, lag_ms: float
                     ) -> np.ndarray:
    """The true length behind first-order-lagged readings: y + tau dy/dt."""
    return np.asarray(length_mm, float) + lag_ms * 1e-3 * np.asarray(speed_mm_s, float)


def first_order_lag(time_s: np.ndarray, signal: np.ndarray, lag_ms: float,
                    step_s: float = 1e-3) -> np.ndarray:
    """What a first-order lag of time constant lag_ms makes of `signal` sampled at
    `time_s` (the sensor's response, for the virtual cell and tests): the exact
    discretisation for a piecewise-linear input (scipy.signal.cont2discrete, "foh") on a
    uniform grid of `step_s`, started at rest, then read back at `time_s`."""
    t = np.asarray(time_s, float)
    u = np.asarray(signal, float)
    if lag_ms <= 0:
        return u.copy()
    grid = np.arange(t[0], t[-1] + step_s, step_s)
    u_grid = np.interp(grid, t, u)
    num, den, _ = scipy.signal.cont2discrete(([1.0], [lag_ms * 1e-3, 1.0]), step_s, method="foh")
    b, a = np.ravel(num), np.ravel(den)
    zi = scipy.signal.lfilter_zi(b, a) * u_grid[0]
    y_grid, _ = scipy.signal.lfilter(b, a, u_grid, zi=zi)
    return np.interp(t, grid, y_grid)


@dataclass(frozen=True)
class Pairing:
    """Readings paired with the joint stream: the pose data (one row per reading used),
    which readings those are, the cable speed of each reading, how many were dropped as
    too fast, and how many fell outside the stream."""

    data: PoseData
    rows: np.ndarray  # indices into the readings
    speed_mm_s: np.ndarray  # (N,) of every reading
    dropped_fast: int
    outside: int


def pair(stream: JointStream, readings: Readings, offset_ms: float, lag_ms: float, *,
         max_speed_mm_s: float | None = None, speed_mm_s: np.ndarray | None = None,
         rows: np.ndarray | None = None, source: str = "") -> Pairing:
    """Pair each reading with the joints at its time + offset and its lag-corrected length
    (module docstring); readings faster than max_speed_mm_s are dropped. `rows` given:
    exactly those readings (as an identification does, for the same rows at every o)."""
    speed = cable_speed_mm_s(readings) if speed_mm_s is None else np.asarray(speed_mm_s)
    inside = inside_stream(stream, readings, offset_ms)
    fast = np.zeros(speed.shape, bool) if max_speed_mm_s is None else (
        np.abs(speed) > max_speed_mm_s)
    if rows is None:
        rows = np.flatnonzero(inside & ~fast)
    rows = np.asarray(rows, int)
    t_c = readings.time_s[rows] + offset_ms * 1e-3
    joints, flange = stream_at(stream, t_c)
    if not np.all(np.isfinite(joints)):
        raise ValueError("a reading paired outside the joint stream (offset too large)")
    length = lag_corrected_mm(readings.length_mm[rows], speed[rows], lag_ms)
    speed, accel = stream_rates_at(stream, t_c)
    data = PoseData(joints, length, flange, source=source, time_s=readings.time_s[rows],
                    approach=motion_signs_at(stream, t_c), speed_deg_s=speed,
                    accel_deg_s2=accel)
    return Pairing(data, rows, speed, int(np.count_nonzero(fast)),
                   int(np.count_nonzero(~inside)))


def jitter_ms(residuals_mm: np.ndarray, speed_mm_s: np.ndarray) -> tuple[float, float]:
    """(jitter, reading noise) from r^2 = s_n^2 + s_j^2 (dy/dt)^2 by least squares: the
    sampling-time jitter s_j in ms and the noise s_n in mm (0 where the fit goes negative)."""
    design = np.column_stack([np.ones_like(speed_mm_s), np.asarray(speed_mm_s) ** 2])
    (noise_var, jitter_var), *_ = np.linalg.lstsq(design, np.asarray(residuals_mm) ** 2,
                                                   rcond=None)
    return float(np.sqrt(max(jitter_var, 0.0)) * 1e3), float(np.sqrt(max(noise_var, 0.0)))


JITTER_BINS = 8  # cable-speed bins of `robust_jitter_ms`
LATE_STAMP_U = 4.0  # a reading this many of its sigmas off may be a late sample


def robust_jitter_ms(residuals_mm: np.ndarray, speed_mm_s: np.ndarray,
                     bins: int = JITTER_BINS) -> tuple[float, float]:
    """(jitter ms, noise mm) as `jitter_ms`, from the readings' core: in each of `bins`
    bins of equal count by |cable speed|, the residuals' normalised MAD s_b (1.4826
    median|r - median r|), then s_b^2 = s_n^2 + s_j^2 mean(v^2) by least squares. A few
    readings sampled well off their stamps (a late host, a late line) leave the MADs as
    they are, where they would set a least-squares jitter and take the weight of every
    fast reading with it."""
    r = np.asarray(residuals_mm, float)
    v2 = np.asarray(speed_mm_s, float) ** 2
    order = np.argsort(v2)
    groups = [g for g in np.array_split(order, bins) if g.size >= 5]
    if len(groups) < 2:
        return jitter_ms(r, np.sqrt(v2))
    scale2 = [(1.482602218505602 * np.median(np.abs(r[g] - np.median(r[g])))) ** 2
              for g in groups]
    design = np.column_stack([np.ones(len(groups)), [v2[g].mean() for g in groups]])
    (noise_var, jitter_var), *_ = np.linalg.lstsq(design, np.asarray(scale2), rcond=None)
    return float(np.sqrt(max(jitter_var, 0.0)) * 1e3), float(np.sqrt(max(noise_var, 0.0)))


LATE_NEIGHBOURS = 15  # readings the local level of `late_samples` is the median of


def late_samples(residuals_mm: np.ndarray, speed_mm_s: np.ndarray, window_s: np.ndarray,
                 u: float = LATE_STAMP_U) -> np.ndarray:
    """(N,) bool: the readings (in time order) the device sampled later than their
    stamps. A reading stamped at t_k that the device sampled at t_k + d reads y(t_k) +
    d dy/dt, so its residual (model minus reading) is about -d dy/dt off its neighbours'
    (the median of `LATE_NEIGHBOURS` about it: a model's error changes slowly): it is
    taken for one when that is at least `u` of its sigmas (the neighbour-relative
    residuals' noise and jitter, `robust_jitter_ms`) and d = -r / (dy/dt) lies inside its
    exchange, 0 < d <= `window_s` (from the request's arrival to the reply's start: the
    device measures in between; NaN: unknown, never). A set-up change shows at rest and
    with either sign; a late sample only in motion, against the cable's direction."""
    r = np.asarray(residuals_mm, float)
    v = np.asarray(speed_mm_s, float)
    r = r - scipy.ndimage.median_filter(r, size=LATE_NEIGHBOURS, mode="nearest")
    jitter, noise_mm = robust_jitter_ms(r, v)
    sigma = np.sqrt(noise_mm**2 + (jitter * 1e-3 * v) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        delay_s = -r / v
    window = np.asarray(window_s, float)
    return (np.abs(r) >= u * np.maximum(sigma, 1e-12)) & (delay_s > 0) & (delay_s <= window)


def reading_weights(speed_mm_s: np.ndarray, noise_mm: float, jitter_ms: float) -> np.ndarray:
    """(N,) each reading's weight s_n^2 / (s_n^2 + s_j^2 (dy/dt)^2) (module docstring); all 1
    when the noise is not known (<= 0)."""
    speed = np.asarray(speed_mm_s, float)
    if not noise_mm > 0:
        return np.ones(speed.shape)
    timing_mm = jitter_ms * 1e-3 * speed
    return noise_mm**2 / (noise_mm**2 + timing_mm**2)
