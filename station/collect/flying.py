"""A flying collection through the cell's devices: the robot flies a path, both streams kept raw.

The robot first goes to the path's start (or, restarting a stopped flight, to the start
of the move it stopped in), unrecorded. Then, while a thread runs the path's moves back
to back (`RobotMover.move_to`: the StationMove handshake, MoveAbsJ to fine points, each
target written as soon as the last one is reached), the indicator is read back to back
as fast as its bus answers (`IndicatorClient.read_timed`; the line's silent interval
after each reply, `inter_frame_s`, is the client's). Each reading keeps both instants of
its exchange on the host's monotonic clock: its request handed to the port plus the
request's wire time (when the device holds the whole request: the reading's stamp), and
its reply received less the reply's wire time (when the device started to answer). The
device measured between the two; the stamp is the request's, taken right before the
write, where the reply's instant carries the device's turnaround (varying) and the
host's own wake-up after the reply. A reading whose reply came late is left out
(`_Reads`, counted). The EGM
listener's feedback is kept whole: each sample's controller clock (feedBack.time),
joints and flange position. Every `BLOCK_S` of host time both are appended to the
streams file and flushed (`station.session.streams`); each start of the path is a
piece (`StreamWriter.start_piece`: the path's time and the controller's at the start).

A set `stop` event (Ctrl-C) ends the flight after the move in progress is read: what was
read is stored, and the file stays incomplete, to be restarted (`restart_move`) or
identified as it stands.

The station's first guess of the clocks' offset, the median over the EGM samples of the
controller time minus the host's receive time, is stored with the streams
(`StreamWriter.note_clock_offset`): the identification starts from it and finds the
offset itself (`station.run.flying.identify`), since the guess carries the network's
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
from station.model.flight_timing import MIN_STREAM_SAMPLES, JointStream, Readings
from station.plan.flying import FlyingPath
from station.session.streams import BLOCK_S, StreamWriter

MAX_FAILED_READS = 20  # indicator reads in a row that may fail before the flight stops
WAYPOINT_TOLERANCE_DEG = 0.02  # joints this near two moves' segments: at their waypoint
LATE_REPLY_S = 0.004  # a reply this much later than the quick ones: its reading left out
QUICK_QUANTILE = 0.05  # the quick replies: this quantile of the flight's
REPLY_POOL = 20_000  # replies the quantile is taken over (the flight's first)
LAST_FEEDBACK_S = 0.05  # waited after the last move for the feedback still on its way


@dataclass(frozen=True)
class FlyingCollected:
    """What a flight stored: readings, EGM samples, the robot time of the path (s), the
    indicator reads that failed (left out), the clock-offset guess (s), where the joints'
    times came from ("controller": feedBack.time; "host": the receive time), the median
    time from a read's request to its reply (ms), whether a stop ended it early, the
    move (index of its first waypoint) it started at, and the readings left out for a
    late reply (`_Reads`)."""

    readings: int
    egm_samples: int
    robot_time_s: float
    failed_reads: int
    clock_offset_estimate_s: float
    egm_clock: str
    read_ms: float = 0.0
    stopped: bool = False
    start_move: int = 0
    late_replies: int = 0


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


class _Reads:
    """The readings since the last take: (stamp, length, reply's start, s). A take leaves
    out the readings whose reply started more than `LATE_REPLY_S` later after their stamp
    than the quickest replies do (their `QUICK_QUANTILE`, over the flight's replies so
    far): the bus answers within its turnaround's spread of those, so something (the
    host, the adapter, the device) held a later one up, and its stamp is then no longer
    the device's sampling instant to within the bus's jitter."""

    def __init__(self) -> None:
        self.times: list[float] = []
        self.lengths: list[float] = []
        self.reply_starts: list[float] = []
        self.replies: list[float] = []  # stamp to reply's start, s
        self.all_replies: list[float] = []
        self.late = 0

    def add(self, t: float, length: float, reply_start_s: float) -> None:
        if self.times and t <= self.times[-1]:
            return
        self.times.append(t)
        self.lengths.append(length)
        self.reply_starts.append(reply_start_s)
        self.replies.append(reply_start_s - t)

    @property
    def held(self) -> int:
        return len(self.times)

    @property
    def median_reply_s(self) -> float:
        pool = self.all_replies + self.replies
        return float(np.median(pool)) if pool else 0.0

    @property
    def quick_reply_s(self) -> float:
        pool = self.all_replies + self.replies
        return float(np.quantile(pool, QUICK_QUANTILE)) if pool else 0.0

    def take(self) -> Readings:
        reply = np.array(self.replies)
        self.all_replies.extend(self.replies[: max(REPLY_POOL - len(self.all_replies), 0)])
        keep = reply <= self.quick_reply_s + LATE_REPLY_S
        self.late += int((~keep).sum())
        out = Readings(np.array(self.times)[keep], np.array(self.lengths)[keep],
                       np.array(self.reply_starts)[keep])
        self.times, self.lengths, self.reply_starts, self.replies = [], [], [], []
        return out


def restart_move(path: FlyingPath, last_joints_deg: np.ndarray | None) -> int:
    """The move (index of its first waypoint) a stopped flight restarts at: the one whose
    straight joint segment the last stored joints lie on (the later one at a waypoint);
    0 when nothing is stored."""
    if last_joints_deg is None:
        return 0
    q = np.asarray(last_joints_deg, float)
    a, b = path.waypoints_deg[:-1], path.waypoints_deg[1:]
    d = b - a
    u = np.clip(np.einsum("ij,ij->i", q - a, d) / np.maximum(np.einsum("ij,ij->i", d, d),
                                                             1e-12), 0.0, 1.0)
    dist = np.linalg.norm(a + u[:, None] * d - q, axis=1)
    return int(np.flatnonzero(dist <= dist.min() + WAYPOINT_TOLERANCE_DEG)[-1])


def _controller_now(listener: Any, wait_s: float = 1.0) -> float | None:
    """The controller's time of the newest EGM sample (the robot at rest), s."""
    deadline = time.monotonic() + wait_s
    while True:
        new = listener.samples_since(time.monotonic() - 0.1)
        if new:
            last = new[-1]
            return last.time_s if last.robot_time_s is None else last.robot_time_s
        if time.monotonic() > deadline:
            return None
        time.sleep(0.005)


def collect_flying(path: FlyingPath, devices: Any, writer: StreamWriter, *,
                   move_timeout_s: float = 60.0, report: Callable[[str], None] = print,
                   start_move: int = 0, stop: threading.Event | None = None
                   ) -> FlyingCollected:
    """Fly `path` from its move `start_move` on the cell's devices
    (`station.run.devices.Devices`) into `writer` (module docstring); `stop` set ends it
    after the move in progress. StationError (one line) when the devices cannot fly it."""
    mover, listener, client = devices.station_mover, devices.egm, devices.indicator
    if mover is None:
        raise StationError("a flying collection needs the station to move the robot "
                           "(the StationMove module; not attended)")
    if listener is None:
        raise StationError("a flying collection needs EGM feedback ([joints] source = "
                           "\"egm\")")
    stop = stop or threading.Event()
    waypoints = path.waypoints_deg[start_move:]
    mover.move_to(list(waypoints[0]), timeout_s=move_timeout_s)  # to the start: unrecorded
    controller_start_s = _controller_now(listener)
    if controller_start_s is None:
        raise StationError("no EGM feedback from the controller: a flying collection needs "
                           "it streaming")
    writer.start_piece(float(path.knot_times_s[start_move]), controller_start_s)
    report(f"flying: at the start of move {start_move + 1}; flying "
           f"{path.duration_s - path.knot_times_s[start_move]:.1f} s of path")
    done = threading.Event()
    failure: list[BaseException] = []

    def fly() -> None:
        try:
            for target in waypoints[1:]:
                if stop.is_set():
                    break
                mover.move_to(list(target), timeout_s=move_timeout_s)
        except BaseException as exc:  # told to the reading loop, which stops the flight
            failure.append(exc)
        finally:
            done.set()

    started = time.monotonic()
    recorder = _EgmRecorder(listener, started)
    reads = _Reads()
    stored = failed = in_a_row = 0
    next_block = started + BLOCK_S
    next_progress = started + 10.0

    def flush(final: bool = False) -> None:
        nonlocal stored
        stream = recorder.take(final)
        if stream is None:
            return
        readings = reads.take()
        writer.append(stream, readings)
        stored += readings.time_s.size

    mover_thread = threading.Thread(target=fly, name="flying mover", daemon=True)
    mover_thread.start()
    request_wire_s, reply_wire_s = client.read_wire_s()
    while not done.is_set():
        try:
            reading = client.read_timed()
        except DeviceError as exc:
            failed += 1
            in_a_row += 1
            if in_a_row > MAX_FAILED_READS:
                stop.set()
                mover_thread.join()
                raise StationError(f"the indicator stopped answering during the flight "
                                   f"({exc})") from None
            continue
        in_a_row = 0
        t = reading.request_s + request_wire_s
        reads.add(t, reading.length_mm, reading.reply_s - reply_wire_s)
        if t >= next_block:
            flush()
            next_block += BLOCK_S
        if t >= next_progress:
            report(f"flying: {t - started:.0f} s, {stored + reads.held} readings")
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
                           recorder.clock, reads.median_reply_s * 1e3, stop.is_set(),
                           start_move, reads.late)
