"""Riding out a device outage during collection, for every front end.

Without this, a pulled indicator cable (or a lost network, or a stalled EGM stream) uses
up a pose's attempts in about a second and the pose is skipped; five skips in a row stop
the run. `HoldingSource` wraps a length or joint source so that a device which stops
answering is reported once (`on_outage`) and then retried until it answers again
(`on_back`), the run is being stopped (`stopping()`), or `max_outage_s` has passed. The
first reading after an outage is marked `faulted`, so the procedure never uses it.

After `max_outage_s` the read raises (`DeviceOutage`), and until the device answers again
further reads fail at once with the device's own error, as without the wrapper: the
procedure skips the pose with the reason and, if nothing comes back, stops after its
consecutive skips. Only outages are held; a device that answers wrongly (bad CRC, an
exception reply, a refused move) raises at once.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from typing import Any

from drivers.abb import rws
from drivers.errors import DeviceError, DeviceTimeout
from station.collect.events import DeviceBack, DeviceLost

DEFAULT_MAX_OUTAGE_S = 300.0


class DeviceOutage(DeviceError):
    """A device stayed silent for longer than the allowed outage."""


def is_outage(exc: BaseException) -> bool:
    """A device that stopped answering (may come back), not one that answered wrongly."""
    if isinstance(exc, rws.RapidMoveTimeout | rws.RwsTlsError):
        return False
    if isinstance(exc, DeviceTimeout | rws.RwsConnectionError):
        return True
    text = str(exc)
    return "serial port" in text or "EGM feedback stopped" in text


class HoldingSource:
    """A length or joint source that waits out an outage of its device (module docstring).

    read: the wrapped source's read method; name: the device, for messages ("indicator").
    on_outage(message) is called once when the device stops answering (message:
    "<name>: <the driver's one line>"), on_back(seconds) once when it answers again.
    stopping() True makes a waiting read give up at once with the device's error (the
    run is being stopped). max_outage_s: the longest wait, s (None: no limit).
    on_reading(reading) sees every reading returned (a tap for live displays).
    """

    def __init__(self, read: Callable[[], Any], name: str, *,
                 on_outage: Callable[[str], None] = lambda message: None,
                 on_back: Callable[[float], None] = lambda seconds: None,
                 stopping: Callable[[], bool] = lambda: False,
                 max_outage_s: float | None = DEFAULT_MAX_OUTAGE_S, retry_s: float = 0.2,
                 on_reading: Callable[[Any], None] = lambda reading: None) -> None:
        self._read = read
        self.name = name
        self.on_outage = on_outage
        self.on_back = on_back
        self.stopping = stopping
        self.max_outage_s = max_outage_s
        self.retry_s = retry_s
        self.on_reading = on_reading
        self.outages = 0
        self._out_since: float | None = None  # set while given up after max_outage_s

    def read_length(self) -> Any:
        return self._call()

    def read_joints(self) -> Any:
        return self._call()

    def _call(self) -> Any:
        reading = self._call_holding()
        self.on_reading(reading)
        return reading

    def _call_holding(self) -> Any:
        try:
            reading = self._read()
        except DeviceError as exc:
            if not is_outage(exc) or self._out_since is not None:
                raise  # answered wrongly, or held for max_outage_s already: as unwrapped
            first = exc
        else:
            return self._after_outage(reading) if self._out_since is not None else reading
        self.outages += 1
        started = time.monotonic()
        self.on_outage(f"{self.name}: {first}")
        while True:
            if self.stopping():
                self._out_since = started
                raise first
            waited = time.monotonic() - started
            if self.max_outage_s is not None and waited >= self.max_outage_s:
                self._out_since = started
                raise DeviceOutage(f"{self.name}: no reply for {waited:.0f} s (max_outage_s "
                                   f"{self.max_outage_s:g}); last: {first}") from None
            time.sleep(self.retry_s)
            try:
                reading = self._read()
            except DeviceError as exc:
                if not is_outage(exc):
                    raise
                first = exc
                continue
            self._out_since = started
            return self._after_outage(reading)

    def _after_outage(self, reading: Any) -> Any:
        """The device answers again: report it; its first reading is not used."""
        started, self._out_since = self._out_since, None
        self.on_back(time.monotonic() - (started or time.monotonic()))
        return dataclasses.replace(reading, faulted=True,
                                   fault=f"{self.name} back after an outage")


def hold_sources(length: Any, joints: Any, *, notify: Callable[..., None],
                 stopping: Callable[[], bool] = lambda: False,
                 max_outage_s: float | None = DEFAULT_MAX_OUTAGE_S, retry_s: float = 0.2,
                 on_length: Callable[[Any], None] = lambda reading: None,
                 on_joints: Callable[[Any], None] = lambda reading: None,
                 ) -> tuple[HoldingSource, HoldingSource]:
    """The length ("indicator") and joint ("joints") sources of a run, both held.

    notify(payload, message) hears of each outage, as `Collector.report` takes it:
    (DeviceLost(name, error), "outage: <name>: <error>; waiting for the device") and
    (DeviceBack(name, outage_s), "<name> answers again after <s> s").
    """
    def wrap(read: Callable[[], Any], name: str, tap: Callable[[Any], None]) -> HoldingSource:
        def lost(message: str) -> None:
            notify(DeviceLost(name, message[len(name) + 2:]),
                   f"outage: {message}; waiting for the device")

        def back(seconds: float) -> None:
            notify(DeviceBack(name, seconds), f"{name} answers again after {seconds:.1f} s")

        return HoldingSource(read, name, on_outage=lost, on_back=back, stopping=stopping,
                             max_outage_s=max_outage_s, retry_s=retry_s, on_reading=tap)

    return (wrap(length.read_length, "indicator", on_length),
            wrap(joints.read_joints, "joints", on_joints))
