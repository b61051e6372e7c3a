"""The virtual cell's timing in flight: the clocks' offset, the drawstring's lag, the bus.

`FlightTiming` is the truth a flying collection identifies (the offset between the
controller's and the host's clock, the drum's first-order lag, each reading's sampling
jitter) and the bus the readings come over (one Modbus RTU read of a float32: a request of
8 bytes and an answer of 9, `FRAME_BYTES` in all, at `baud` with 10 bits per byte, plus a
turnaround drawn uniformly in `turnaround_ms`). `draw_timing` draws the
truth per seed. Both the in-process flight (`station.sim.flying`) and the fakes of a
virtual cell in motion (`station.sim.cell`, `SimSettings.flight`) use it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

REQUEST_BYTES = 8  # unit, function, address (2), count (2), CRC (2)


def read_frame_bytes(registers: int = 2) -> int:
    """Both frames of one Modbus RTU read of `registers` registers: the request and the
    answer (unit, function, byte count, the registers, CRC), bytes."""
    return REQUEST_BYTES + 5 + 2 * int(registers)


FRAME_BYTES = read_frame_bytes(2)  # a float32 read, both frames


@dataclass(frozen=True)
class FlightTiming:
    """The virtual cell's timing truth and bus model."""

    offset_ms: float = 7.0  # t_c - t_h
    lag_ms: float = 12.0  # the drawstring's time constant
    jitter_ms: float = 0.2  # each reading's sampling time about its stamp
    egm_rate_hz: float = 250.0
    egm_jitter_ms: float = 0.02
    baud: float = 115200.0
    turnaround_ms: tuple[float, float] = (0.5, 4.0)

    def to_json(self) -> dict:
        return {"offset_ms": self.offset_ms, "lag_ms": self.lag_ms, "jitter_ms": self.jitter_ms}


def draw_timing(seed: int, egm_rate_hz: float = 250.0) -> FlightTiming:
    """The seeded timing truth: offset uniform in +-20 ms, lag in 8..16 ms."""
    rng = np.random.default_rng([seed, 2602])
    return FlightTiming(float(rng.uniform(-20.0, 20.0)), float(rng.uniform(8.0, 16.0)),
                        egm_rate_hz=egm_rate_hz)


def wire_time_s(timing: FlightTiming, frame_bytes: int = FRAME_BYTES) -> float:
    """Both frames of one read on the wire at the baud rate (10 bits per byte), s."""
    return frame_bytes * 10 / timing.baud


def request_wire_s(timing: FlightTiming) -> float:
    """A read request's time on the wire (its `REQUEST_BYTES`, 10 bits each), s: from the
    station's write to the device holding the whole request."""
    return REQUEST_BYTES * 10 / timing.baud


def line_time_s(timing: FlightTiming, rng: np.random.Generator,
                frame_bytes: int = FRAME_BYTES) -> float:
    """One read's time on the RS485 line, s: both frames plus a turnaround."""
    low, high = timing.turnaround_ms
    return wire_time_s(timing, frame_bytes) + float(rng.uniform(low, high)) * 1e-3
