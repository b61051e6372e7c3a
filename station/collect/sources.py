"""What the acquisition procedure needs of the devices, and adapters onto the drivers.

The procedure (`station.collect.procedure`) sees three small protocols, so the CLI, the TUI and the
tests run the same code against the real cell, the virtual cell's fakes or anything else
that can answer them:

  - `LengthSource.read_length() -> LengthReading`: one cable length, mm.
  - `JointSource.read_joints() -> JointReading`: six joint angles, deg, and the
    controller's flange position, mm (None when it gives none).
  - `RobotMover.move_to(joints_deg, timeout_s)`: returns when the robot stands there.

Each reading carries `faulted`: True when the device had a fault while it was taken (a
retried Modbus transaction, an RWS request that needed a retry, a stale EGM stream).
Such a reading is a valid number but its moment is uncertain, so the procedure never
uses it. Device failures that survive the drivers' retries raise `drivers.errors.DeviceError`.
Times are `time.monotonic()` seconds. Opening the devices of a cell: `station.run.devices`.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from drivers.abb import rws
from drivers.errors import DeviceError

if TYPE_CHECKING:
    from drivers.abb.egm import EgmListener
    from drivers.abb.rws import RapidMover, RwsClient
    from drivers.indicator import IndicatorClient


@dataclass(frozen=True)
class LengthReading:
    time_s: float
    length_mm: float
    faulted: bool = False
    fault: str = ""


@dataclass(frozen=True)
class JointReading:
    time_s: float
    joints_deg: np.ndarray  # (6,)
    cartesian_mm: np.ndarray | None  # (3,) flange in the base frame, or None
    faulted: bool = False
    fault: str = ""


@runtime_checkable
class LengthSource(Protocol):
    def read_length(self) -> LengthReading: ...


@runtime_checkable
class JointSource(Protocol):
    def read_joints(self) -> JointReading: ...


@runtime_checkable
class RobotMover(Protocol):
    def move_to(self, joints_deg: Sequence[float], timeout_s: float = 60.0) -> None: ...


# -- adapters onto the drivers ---------------------------------------------------------------

class IndicatorLengthSource:
    """Cable length from a `drivers.indicator.IndicatorClient`.

    A reading is `faulted` when the client counted a fault (bad CRC, timeout, exception
    reply) during it, i.e. the value came from a retry.
    """

    def __init__(self, client: IndicatorClient) -> None:
        self.client = client

    def read_length(self) -> LengthReading:
        before = self.client.stats.faults
        (t, length_mm), = self.client.read_samples(1)
        faults = self.client.stats.faults - before
        return LengthReading(t, length_mm, faults > 0,
                             f"{faults} indicator fault(s), value from a retry" if faults else "")

    def close(self) -> None:
        self.client.close()


class RwsJointSource:
    """Joints and flange position from an `RwsClient` (two GET requests per reading).

    A reading whose two requests took longer than `max_read_s` (a 503 retry, a
    re-authentication) is `faulted`: the joints belong to an uncertain moment.
    """

    def __init__(self, client: RwsClient, max_read_s: float = 0.1, cartesian: bool = True
                 ) -> None:
        self.client = client
        self.max_read_s = float(max_read_s)
        self.cartesian = cartesian

    def read_joints(self) -> JointReading:
        start = time.monotonic()
        joints = np.array(self.client.joints_deg(), float)
        cart = np.array(self.client.cartesian_mm(), float) if self.cartesian else None
        end = time.monotonic()
        slow = end - start > self.max_read_s
        fault = f"RWS read took {1e3 * (end - start):.0f} ms" if slow else ""
        return JointReading((start + end) / 2, joints, cart, slow, fault)

    def close(self) -> None:
        self.client.close()


class EgmJointSource:
    """Joints and flange position from an `EgmListener` (the newest feedback message).

    A reading is `faulted` when the newest message is older than `max_age_s` (the stream
    stalled or lost several messages in a row).
    """

    def __init__(self, listener: EgmListener, max_age_s: float = 0.02,
                 first_timeout_s: float = 2.0) -> None:
        self.listener = listener
        self.max_age_s = float(max_age_s)
        self.first_timeout_s = float(first_timeout_s)

    def read_joints(self) -> JointReading:
        sample = self.listener.latest()
        if sample is None:
            sample = self.listener.wait_sample(self.first_timeout_s)
        now = time.monotonic()
        age = now - sample.time_s
        if age > 1.0:
            raise DeviceError(f"EGM feedback stopped: the newest message is {age:.1f} s old")
        cart = None if sample.cartesian_mm is None else np.array(sample.cartesian_mm, float)
        stale = age > self.max_age_s
        return JointReading(sample.time_s, np.array(sample.joints_deg, float), cart, stale,
                            f"EGM message {1e3 * age:.0f} ms old" if stale else "")

    def close(self) -> None:
        self.listener.stop()


class MoveRefused(DeviceError):
    """The controller refused the target itself (outside its limits, unreachable):
    trying the same pose again cannot help, so the procedure skips it."""


class RapidRobotMover:
    """`RobotMover` over RWS: the StationMove RAPID handshake (`drivers.abb.rws.RapidMover`).

    A move the RAPID module failed (`RapidMoveError`: target outside the axis limits,
    MoveAbsJ error) becomes `MoveRefused`; other device errors pass through.
    """

    def __init__(self, mover: RapidMover) -> None:
        self.mover = mover

    def move_to(self, joints_deg: Sequence[float], timeout_s: float = 60.0) -> None:
        try:
            self.mover.move_to(list(joints_deg), timeout_s=timeout_s)
        except rws.RapidMoveError as exc:
            raise MoveRefused(str(exc)) from None
