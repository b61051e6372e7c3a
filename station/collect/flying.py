"""A flying collection through the cell's devices: the robot flies a path, both streams kept raw.

The robot first goes to the path's start (not recorded). Then, while a thread runs the
path's moves back to back (`RobotMover.move_to`: the StationMove handshake, MoveAbsJ to
fine points, each target written as soon as the last one is reached), the indicator is
read back to back as fast as its bus answers (`IndicatorClient.read_samples`), each
reading stamped with the host's monotonic clock as its request leaves: the indicator
answers with what it measured as the request arrived, and the reply's wire and
turnaround time (3-7 ms, varying) would only add their variation to the stamp as
sampling jitter; their constant part goes into the clock offset. The EGM listener's
feedback is kept whole: each sample's controller clock
(feedBack.time), joints and flange position. Every `BLOCK_S` of host time both are
appended to the streams file and flushed (`station.session.streams`).

The station's first guess of the clocks' offset, the median over the EGM samples of the
controller time minus the host's receive time, is stored with the streams
(`StreamWriter.note_clock_offset`): the identification starts from it and finds the
offset itself (`station.run.flying_identify`), since the guess carries the network's
latency and the readings their bus time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from drivers.errors import DeviceError
from station.errors import StationError
from station.model.timing import MIN_STREAM_SAMPLES, JointStream, Readings
from station.plan.flying import FlyingPath
from station.session.streams import BLOCK_S, StreamWriter

MAX_FAILED_READS = 20  # indicator reads in a row that may fail before the flight stops
LAST_FEEDBACK_S = 0.05  # waited after the last move for the feedback still on its way


@dataclass(frozen=True)
class FlyingCollected:
    """What a flight stored: readings, EGM samples, the robot time of the path (s), the
    indicator reads that failed (left out), the clock-offset guess (s) and where the
    joints' times came from ("controller": feedBack.time; "host": the receive time)."""

    readings: int
    egm_samples: int
    robot_time_s: float
    failed_reads: int
    clock_offset_estimate_s: float
    egm_clock: str


class _EgmRecorder:
    """The EGM samples received since the last take, as a block of strictly increasing
    controller times (a block needs `MIN_STREAM_SAMPLES`: fewer wait for the next)."""

    def __init__(self, listener: Any, since_s: float) -> None:
        self.listener = listener
        self.since_s = since_s
        self.held: list[Any] = []
        self.last_controller_s = -np.inf
        self.offsets_s: list[float] = []
        self.clock = "controller"
        self.count = 0

    def take(self, final: bool = False) -> JointStream | None:
        new = self.listener.samples_since(self.since_s)
        if new:
            self.since_s = new[-1].time_s + 1e-9
        for sample in new:
            if sample.cartesian_mm is None:
                raise StationError("EGM feedback without the flange position "
                                   "(feedBack.cartesian): a flying collection needs it")
            if sample.robot_time_s is None:
                self.clock = "host"
            stamp = sample.time_s if sample.robot_time_s is None else sample.robot_time_s
            if stamp > self.last_controller_s:
                self.held.append((stamp, sample))
                self.last_controller_s = stamp
                self.offsets_s.append(stamp - sample.time_s)
        if len(self.held) < MIN_STREAM_SAMPLES or (final and not self.held):
            return None
        stamps = np.array([h[0] for h in self.held])
        joints = np.array([h[1].joints_deg for h in self.held], float)
        flange = np.array([h[1].cartesian_mm for h in self.held], float)
        self.count += len(self.held)
        self.held = []
        return JointStream(stamps, joints, flange)


def collect_flying(path: FlyingPath, devices: Any, writer: StreamWriter, *,
                   move_timeout_s: float = 60.0, report: Callable[[str], None] = print
                   ) -> FlyingCollected:
    """Fly `path` on the cell's devices (`station.run.devices.Devices`) into `writer`
    (module docstring). StationError (one line) when the devices cannot fly it."""
    mover, listener, client = devices.station_mover, devices.egm, devices.indicator
    if mover is None:
        raise StationError("a flying collection needs the station to move the robot "
                           "(the StationMove module; not attended)")
    if listener is None:
        raise StationError("a flying collection needs EGM feedback ([joints] source = "
                           "\"egm\")")
    mover.move_to(list(path.waypoints_deg[0]), timeout_s=move_timeout_s)  # to the start
    done = threading.Event()
    failure: list[BaseException] = []

    def fly() -> None:
        try:
            for target in path.waypoints_deg[1:]:
                mover.move_to(list(target), timeout_s=move_timeout_s)
        except BaseException as exc:  # told to the reading loop, which stops the flight
            failure.append(exc)
        finally:
            done.set()

    started = time.monotonic()
    recorder = _EgmRecorder(listener, started)
    times: list[float] = []
    lengths: list[float] = []
    stored = failed = in_a_row = 0
    next_block = started + BLOCK_S
    next_progress = started + 10.0

    def flush(final: bool = False) -> None:
        nonlocal stored
        stream = recorder.take(final)
        if stream is None:
            return
        writer.append(stream, Readings(np.array(times), np.array(lengths)))
        stored += len(times)
        times.clear()
        lengths.clear()

    mover_thread = threading.Thread(target=fly, name="flying mover", daemon=True)
    mover_thread.start()
    while not done.is_set():
        t = time.monotonic()  # the request leaves (module docstring)
        try:
            (_, length), = client.read_samples(1)
        except DeviceError as exc:
            failed += 1
            in_a_row += 1
            if in_a_row > MAX_FAILED_READS:
                raise StationError(f"the indicator stopped answering during the flight "
                                   f"({exc})") from None
            continue
        in_a_row = 0
        if not times or t > times[-1]:
            times.append(t)
            lengths.append(length)
        if t >= next_block:
            flush()
            next_block += BLOCK_S
        if t >= next_progress:
            report(f"flying: {t - started:.0f} s, {stored + len(times)} readings")
            next_progress += 10.0
    robot_time_s = time.monotonic() - started
    mover_thread.join()
    time.sleep(LAST_FEEDBACK_S)
    flush(final=True)
    if failure:
        raise StationError(f"the flight stopped: {failure[0]}")
    estimate = float(np.median(recorder.offsets_s)) if recorder.offsets_s else 0.0
    writer.note_clock_offset(estimate, recorder.clock)
    return FlyingCollected(stored, recorder.count, robot_time_s, failed, estimate,
                           recorder.clock)
