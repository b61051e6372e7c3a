"""Probing one device from the command line: `station read-indicator` and `station
read-joints` read the indicator, the controller over RWS or its EGM feedback once, with
the options they were given instead of a cell configuration (`station.run.devices`
connects them). Each returns plain values; the commands print them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

from station.run.devices import connect_indicator, connect_rws, listen_egm

if TYPE_CHECKING:
    from drivers.indicator import RegisterMap


def read_indicator(port: str, register_map: RegisterMap, *, samples: int, interval_s: float,
                   timeout_s: float, retries: int) -> list[float]:
    """`samples` cable lengths, mm, `interval_s` apart (0: as fast as the line allows)."""
    client = connect_indicator(port, register_map, timeout_s=timeout_s, retries=retries)
    try:
        return [length for _, length in client.read_samples(samples, interval_s)]
    finally:
        client.close()


@dataclass(frozen=True)
class JointsRead:
    """One reading of the robot: joints (deg), the flange position in the base frame (mm,
    None when the source gives none) and, for EGM, the feedback rate (Hz)."""

    joints_deg: list[float]
    cartesian_mm: list[float] | None
    rate_hz: float | None = None

    def to_json(self) -> dict[str, object]:
        """`station read-joints --json`: joints_deg, cartesian_mm (and rate_hz for EGM)."""
        doc: dict[str, object] = {"joints_deg": self.joints_deg,
                                  "cartesian_mm": self.cartesian_mm}
        if self.rate_hz is not None:
            doc["rate_hz"] = self.rate_hz
        return doc


def read_rws(url: str, *, rw: int | None, user: str | None, password: str | None,
             verify_tls: bool | str, timeout_s: float) -> JointsRead:
    """The joints and flange position the controller reports over RWS."""
    client = connect_rws(url, rw=rw, user=user, password=password, verify_tls=verify_tls,
                         timeout_s=timeout_s)
    with client:
        return JointsRead(list(client.joints_deg()), list(client.cartesian_mm()))


def read_egm(port: int, *, host: str, timeout_s: float, window_s: float) -> JointsRead:
    """The newest EGM feedback after listening `window_s` (the first message within
    `timeout_s`, DeviceError if none), and the rate it arrived at."""
    listener = listen_egm(port, host)
    try:
        sample = listener.wait_sample(timeout_s)
        time.sleep(max(0.0, window_s))
        sample = listener.latest() or sample
        rate_hz = listener.stats.rate_hz
    finally:
        listener.stop()
    cartesian = list(sample.cartesian_mm) if sample.cartesian_mm is not None else None
    return JointsRead(list(sample.joints_deg), cartesian, rate_hz)
