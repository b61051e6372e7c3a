r"""The virtual cell in flight: the true robot follows a path; EGM and the indicator stream.

Given a `FlyingPath` (`station.plan.flying`, times from its start on the controller's
clock), `fly` makes the two raw streams a flying collection records, from the cell's
hidden truth (`VirtualCell.truth`, with its [errors] on sim-real.toml) and timing models:

- EGM feedback every 1 / egm_rate_hz (250 Hz: 4 ms) on the controller's clock t_c, each
  sample taken `egm_jitter_ms` (Gaussian) off its stamp, the joints rounded as the cell's
  readout rounds them and the flange position from the controller's nominal model;
- indicator readings at bus timing on the host's clock t_h = t_c - offset: one Modbus RTU
  float32 read is a request of 8 bytes and an answer of 9 (`FRAME_BYTES` in all) at
  `baud` (10 bits per byte) plus a turnaround drawn uniformly in `turnaround_ms`; each
  sampled `jitter_ms` (Gaussian) off its stamp;
- the drawstring answers as a first-order lag of `lag_ms` (`station.model.flight_timing.
  first_order_lag`), plus the cell's Gaussian noise.

The truth of the timing (offset, lag) is drawn per seed (`draw_timing`). The lost motion
follows the sign of each joint's speed. With the cell's compliance on, the joints bend
under the arm's inertia as well as its weight: the path's joint speeds and accelerations
load each link's mass centre (`station.model.terms.statics`, d'Alembert). Not modelled in
flight (said in docs/collection.md): the thermal growth over the path (the links stay as
at the first visit), the repeatability scatter per visit. The streams are made
in-process from the truth, not served through the drivers' fakes.
"""

from __future__ import annotations

import numpy as np

from station.model.flight_timing import JointStream, Readings, first_order_lag
from station.plan.flying import FlyingPath
from station.sim.cell import VirtualCell, quantize
from station.sim.flight_timing import FRAME_BYTES, FlightTiming, draw_timing, wire_time_s

__all__ = ["FRAME_BYTES", "FlightTiming", "draw_timing", "fly", "reading_times_s",
           "true_length_mm"]
CONTROLLER_EPOCH_S = 1000.0  # where the controller's clock stands at the path's start


def reading_times_s(start_s: float, end_s: float, timing: FlightTiming,
                    rng: np.random.Generator) -> np.ndarray:
    """Host stamps of back-to-back indicator reads from start_s to end_s (bus timing)."""
    wire_s = wire_time_s(timing)
    low, high = timing.turnaround_ms
    n = int((end_s - start_s) / (wire_s + low * 1e-3)) + 2
    gaps = wire_s + rng.uniform(low, high, n) * 1e-3
    t = start_s + np.cumsum(gaps)
    return t[t <= end_s]


def _approach(joints_deg: np.ndarray) -> np.ndarray:
    """Sign of each joint's motion at each sample, the last one held while it stands."""
    step = np.diff(joints_deg, axis=0, prepend=joints_deg[:1])
    sign = np.sign(step)
    sign[0] = np.where(sign[0] == 0, 1.0, sign[0])
    for i in range(1, sign.shape[0]):  # forward fill while a joint stands still
        still = sign[i] == 0
        sign[i, still] = sign[i - 1, still]
    return sign


def true_length_mm(cell: VirtualCell, joints_deg: np.ndarray, step_s: float = 1e-3,
                   inertia: bool = True) -> np.ndarray:
    """The true cable length along a path sampled every step_s (errors on: joints bent by
    the loads and, with `inertia`, by the arm's accelerations; lagging joints)."""
    truth = cell.truth_at(0)
    if truth.errors is None:
        return truth.length_mm(joints_deg)
    rates = None
    if inertia:
        speed = np.gradient(joints_deg, step_s, axis=0)
        rates = (speed, np.gradient(speed, step_s, axis=0))
    return truth.length_mm(joints_deg, _approach(joints_deg), rates_deg=rates)


def fly(cell: VirtualCell, path: FlyingPath, timing: FlightTiming, *, seed: int = 0,
        start_s: float = 0.0, controller_start_s: float | None = None, piece: int = 0
        ) -> tuple[JointStream, Readings]:
    """The EGM stream and the indicator readings of the path from start_s (its time, s)
    to its end (module docstring), the robot at rest there at controller time
    controller_start_s (default: `CONTROLLER_EPOCH_S` + start_s); `piece` > 0: a restart,
    with its own draws."""
    s = cell.settings
    rng = np.random.default_rng([seed, 2603, piece] if piece else [seed, 2603])
    end_s = path.duration_s
    offset_s = timing.offset_ms * 1e-3
    clock_s = (CONTROLLER_EPOCH_S + start_s if controller_start_s is None
               else controller_start_s) - start_s  # the controller's time at path time 0
    # EGM: controller clock
    period = 1.0 / timing.egm_rate_hz
    stamps = clock_s + start_s + np.arange(0.0, end_s - start_s + 0.5 * period, period)
    actual = stamps + rng.normal(0.0, timing.egm_jitter_ms * 1e-3, stamps.size)
    q = path.joints_at(actual - clock_s)
    flange = quantize(cell.truth.controller_flange_mm(q), s.flange_resolution_mm)
    stream = JointStream(stamps, quantize(q, s.joint_resolution_deg), flange)
    # the true length on a 1 ms grid of host time, lagged by the drum (at rest at the start)
    grid = np.arange(start_s, end_s + 1e-3, 1e-3) + clock_s - offset_s
    true = true_length_mm(cell, path.joints_at(grid + offset_s - clock_s))
    lagged = first_order_lag(grid, true, timing.lag_ms)
    # the indicator: host clock, bus timing
    host = reading_times_s(grid[0], grid[-1], timing, rng)
    sampled = host + rng.normal(0.0, timing.jitter_ms * 1e-3, host.size)
    value = np.interp(sampled, grid, lagged) + rng.normal(0.0, s.length_noise_mm, host.size)
    return stream, Readings(host, value)
