"""The acquisition procedure: move, settle, sample, check, store -- pose by pose.

One `Collector` runs a list of plan poses against three sources (`station.collect.sources`):
a `RobotMover` (or the operator, attended), a `JointSource` and a `LengthSource`. The
CLI, the TUI and the tests run this same procedure; they differ only in what they
subscribe to its events and in who answers its questions.

Per pose (attempts up to `max_attempts`, then the pose is skipped with the reason):

1. Move. Unattended: `mover.move_to(target)` (StationMove over RWS) and wait for
   arrival; with `approach_deg`, by way of the target less that angle on every joint, so
   every joint arrives moving up (its backlash always on the same side). Attended: emit
   `awaiting_move` and wait until the front end calls `confirm_moved()` (or `skip()` /
   `stop()`).
2. Settle. Read length and joints until, over the last `settle_window_s` and at least
   `settle_min_readings` readings, the length's standard deviation is within
   `settle_length_std_mm` and every joint's peak-to-peak within `settle_joint_ptp_deg`;
   give up after `settle_timeout_s`.
3. Sample. `n_samples` paired readings (length, then joints), with timestamps. A reading
   taken during a device fault (`faulted`) is dropped and another taken instead, up to
   `max_read_factor * n_samples` reads. The pose's values are a robust mean (median, or
   trimmed mean) of the good readings; their standard deviation is its spread.
4. Check. Rejected (and tried again) when: a device failed; fewer than `min_samples`
   good readings; the length spread exceeds `max_length_spread_mm`; a joint moved more
   than `max_joint_ptp_deg` during sampling; the joints are further than
   `target_tolerance_deg` from the target; the length is outside `cable_range_mm`.
   Attended, the operator reviews every pose (`accept`, `retake`, `skip`): a pose whose
   only problem is its spread may be accepted anyway (flags OPERATOR_ACCEPTED and
   LENGTH_UNSTABLE); the other problems cannot be overridden.
5. Store. An `accepted` event carries the `PoseRecord` with every raw sample; the
   session subscriber (`SessionSubscriber`) writes it at once. Readings from the settle
   phase, faulted readings and rejected attempts are never stored.

`Collector._attempt` runs steps 1 to 5 once, one method each (`_move`, `_settle_step`,
`_sample`, `_check_step`, `_decide`, `_store`); `_pose` repeats it and turns what it
raised into a retry or a skip. A pose ends in a `PoseOutcome`; the front ends' answers
travel as `Answer(Reply, reason)`, and `waiting_for` says which of them (`Wait`) is awaited.

A device that stops answering (a pulled cable) is waited out, up to `max_outage_s`, by
`station.collect.outage.HoldingSource`, which the front ends wrap around the sources; it tells
the subscribers through `report()` (`device_lost`, `device_back`).

Subscribers are plain callables taking a `CollectEvent`, called synchronously on the
procedure's thread in subscription order; one that raises stops the run (so a failed
session write is never silently passed over). `pause()`, `resume()` and `stop()` are
thread-safe and honoured between poses; `stop()` also ends an operator wait.
"""

from __future__ import annotations

import contextlib
import enum
import math
import queue
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from drivers.errors import DeviceError, FakeFailed
from station.collect.events import (
    Accepted,
    AwaitingMove,
    AwaitingReview,
    CollectEvent,
    DeviceBack,
    DeviceFailed,
    DeviceLost,
    EventKind,
    Moving,
    Paused,
    PoseStarted,
    PoseTiming,
    Progress,
    Rejected,
    Resumed,
    RunFinished,
    RunStarted,
    Sampled,
    Sampling,
    Settling,
    Skipped,
    Stopped,
    Subscriber,
)
from station.collect.samples import PoseCheck, Sample, SettleDetector, check_samples, make_record
from station.collect.settings import CollectSettings
from station.collect.sources import JointSource, LengthSource, MoveRefused, RobotMover
from station.errors import StationError
from station.plan.reference import reference_rows
from station.session.schema import PoseFlag, pose_message


@dataclass
class CollectSummary:
    """What a run did."""

    accepted: list[int] = field(default_factory=list)
    skipped: dict[int, str] = field(default_factory=dict)
    rejected: int = 0
    stopped: bool = False
    stop_reason: str = ""
    elapsed_s: float = 0.0
    timings: list[PoseTiming] = field(default_factory=list)


class PoseOutcome(enum.Enum):
    """How one plan pose ended: stored, or given up (skipped, with its reason)."""

    ACCEPTED = "accepted"
    SKIPPED = "skipped"


class Wait(enum.StrEnum):
    """What the procedure waits for the operator to do (`Collector.waiting_for`)."""

    MOVE = "move"  # move the robot to the target: `confirm_moved()` or `skip()`
    REVIEW = "review"  # judge the pose: `accept()`, `retake()` or `skip()`


class Reply(enum.Enum):
    """The operator's answers, and `stop()`, which ends any wait."""

    MOVED = "moved"
    ACCEPT = "accept"
    RETAKE = "retake"
    SKIP = "skip"
    STOP = "stop"


@dataclass(frozen=True)
class Answer:
    """One answer from the front end's thread; `reason` is a skip's."""

    reply: Reply
    reason: str = ""


class _Stop(Exception):
    """stop() was requested while the procedure waited for the operator."""


class _Skip(Exception):
    """The operator skipped the pose."""


class _Rejected(Exception):
    """This attempt failed its checks."""


@dataclass
class _Pose:
    """One plan pose in progress: which, since when, where its time went, and what its
    attempts so far left for the next (move again first? why? did any need a retry?)."""

    index: int
    k: int
    target: np.ndarray
    started_s: float
    timing: dict[str, float] = field(
        default_factory=lambda: {"move_s": 0.0, "settle_s": 0.0, "sample_s": 0.0})
    need_move: bool = True
    move_reasons: tuple[str, ...] = ()  # why the operator is asked to move it again
    retried: bool = False
    last_reason: str = ""

    @property
    def where(self) -> dict[str, int]:
        """The event fields that place an event at this pose."""
        return {"plan_index": self.index, "k": self.k}


# -- the procedure ---------------------------------------------------------------------------

class Collector:
    """Runs plan poses through move, settle, sample, check, store (module docstring).

    plan_joints_deg: (P, 6) targets. todo: plan indices to run, in order (default all).
    mover: None means attended (the operator moves the robot). resumed: the first
    accepted pose gets the RESUMED flag.
    """

    def __init__(
        self,
        plan_joints_deg: np.ndarray,
        length: LengthSource,
        joints: JointSource,
        mover: RobotMover | None,
        settings: CollectSettings | None = None,
        *,
        todo: Sequence[int] | None = None,
        resumed: bool = False,
    ) -> None:
        self.plan = np.asarray(plan_joints_deg, float)
        if self.plan.ndim != 2 or self.plan.shape[1] != 6:
            raise StationError(f"the plan must be P x 6 joint angles, got {self.plan.shape}")
        self.length = length
        self.joints = joints
        self.mover = mover
        self.settings = settings or CollectSettings()
        self.todo = list(range(len(self.plan)) if todo is None else todo)
        for index in self.todo:
            if not 0 <= index < len(self.plan):
                raise StationError(f"plan index {index} outside the plan (0..{len(self.plan) - 1})")
        self.resumed = resumed
        self.reference = reference_rows(self.plan)  # visits of the reference pose
        self._subscribers: list[Subscriber] = []
        self._stop = threading.Event()
        self._running = threading.Event()
        self._running.set()  # set = not paused
        self._answers: queue.Queue[Answer] = queue.Queue()
        self._waiting: Wait | None = None
        self.wall_offset_s = time.time() - time.monotonic()
        self.summary = CollectSummary()
        self._started = 0.0
        self._last_spread: float | None = None
        self._pose_times: list[float] = []

    @property
    def attended(self) -> bool:
        return self.mover is None

    # -- subscribers and controls (thread-safe) --------------------------------------------
    def subscribe(self, subscriber: Subscriber) -> Callable[[], None]:
        """Call `subscriber(event)` for every event; returns a function that unsubscribes."""
        self._subscribers.append(subscriber)
        return lambda: self._subscribers.remove(subscriber)

    def pause(self) -> None:
        """Hold before the next pose (the current one finishes)."""
        self._running.clear()

    def resume(self) -> None:
        self._running.set()

    @property
    def paused(self) -> bool:
        return not self._running.is_set()

    def stop(self) -> None:
        """End the run after the current pose (at once if it waits for the operator)."""
        self._stop.set()
        self._running.set()
        self._answers.put(Answer(Reply.STOP))

    @property
    def stop_requested(self) -> bool:
        return self._stop.is_set()

    @property
    def waiting_for(self) -> Wait | None:
        """What the procedure waits for the operator to do, else None."""
        return self._waiting

    def confirm_moved(self) -> None:
        """Attended: the robot stands at the requested target."""
        self._answer(Answer(Reply.MOVED))

    def accept(self) -> None:
        """Attended review: store the pose (refused if it has a hard problem)."""
        self._answer(Answer(Reply.ACCEPT))

    def retake(self) -> None:
        """Attended review: settle and sample this pose again."""
        self._answer(Answer(Reply.RETAKE))

    def skip(self, reason: str = "skipped by the operator") -> None:
        """Attended: give up this pose (while moving or at review)."""
        self._answer(Answer(Reply.SKIP, reason))

    def report(self, payload: DeviceLost | DeviceBack, message: str) -> None:
        """Emit an outage (`DeviceLost`) or its end (`DeviceBack`) for a source wrapper
        (`station.collect.outage`), so every subscriber (the session log, the progress line) hears
        of it. Call it on the procedure's thread, i.e. from inside a read."""
        if not isinstance(payload, DeviceLost | DeviceBack):
            raise TypeError(f"report({payload!r}): only DeviceLost or DeviceBack")
        self._emit(payload, message=message)

    def _answer(self, answer: Answer) -> None:
        """Queue an operator answer; one given while nothing waits is stale and dropped."""
        if self._waiting is not None:
            self._answers.put(answer)

    # -- events ----------------------------------------------------------------------------
    def _emit(self, payload: Any, **fields: Any) -> CollectEvent:
        event = CollectEvent(time.time(), payload, n=len(self.todo), **fields)
        for subscriber in list(self._subscribers):
            subscriber(event)
        return event

    def progress(self) -> Progress:
        done = len(self.summary.accepted) + len(self.summary.skipped)
        elapsed = time.monotonic() - self._started if self._started else 0.0
        remaining = len(self.todo) - done
        eta = None
        if self._pose_times:
            eta = float(np.mean(self._pose_times[-20:])) * remaining
        return Progress(done, len(self.todo), len(self.summary.accepted), len(self.summary.skipped),
                        self.summary.rejected, elapsed, eta, self._last_spread)

    # -- run -------------------------------------------------------------------------------
    def run(self) -> CollectSummary:
        """Run every pose in `todo` (or until stopped); returns the summary."""
        s = self.settings
        self._started = time.monotonic()
        mode = "attended" if self.attended else "unattended"
        self._emit(RunStarted(len(self.todo), self.attended),
                   message=f"{len(self.todo)} poses, {mode}")
        consecutive_skips = 0
        for k, index in enumerate(self.todo, start=1):
            if self._stop.is_set():
                break
            if not self._running.is_set():
                self._emit(Paused(), message="paused before the next pose", k=k)
                self._running.wait()
                if self._stop.is_set():
                    break
                self._emit(Resumed(), message="resumed", k=k)
            pose_start = time.monotonic()
            try:
                outcome = self._pose(index, k)
            except _Stop:
                break
            self._pose_times.append(time.monotonic() - pose_start)
            consecutive_skips = consecutive_skips + 1 if outcome is PoseOutcome.SKIPPED else 0
            self._emit(self.progress(), k=k)
            if consecutive_skips >= s.max_consecutive_skips and k < len(self.todo):
                self.summary.stopped = True
                self.summary.stop_reason = (
                    f"{consecutive_skips} poses in a row were skipped; check the devices"
                )
                break
        done = len(self.summary.accepted) + len(self.summary.skipped)
        if done < len(self.todo) and not self.summary.stopped:
            self.summary.stopped = True
            self.summary.stop_reason = "stop requested"
        self.summary.elapsed_s = time.monotonic() - self._started
        if self.summary.stopped:
            self._emit(Stopped(self.summary.stop_reason, self.progress()),
                       message=f"stopped after {done} of {len(self.todo)} poses: "
                       f"{self.summary.stop_reason}")
        self._emit(RunFinished(self.progress()),
                   message=f"{len(self.summary.accepted)} accepted, {len(self.summary.skipped)} "
                   f"skipped, {self.summary.rejected} rejected attempts in "
                   f"{self.summary.elapsed_s:.1f} s")
        return self.summary

    # -- one pose: attempts until one is stored, or the pose is given up --------------------
    def _pose(self, index: int, k: int) -> PoseOutcome:
        s = self.settings
        pose = _Pose(index, k, self.plan[index], time.monotonic())
        self._emit(PoseStarted(pose.target), **pose.where,
                   message=f"pose {k} of {len(self.todo)} (plan {index})")
        for attempt in range(1, s.max_attempts + 1):
            try:
                return self._attempt(pose, attempt)
            except _Skip as skip:
                reason = str(skip) or "skipped by the operator"
                if pose.move_reasons and not reason.startswith(pose.move_reasons[0]):
                    reason = with_operator_reason(pose.move_reasons, reason)  # the checks first
                return self._skip(pose, reason)
            except MoveRefused as exc:
                self._emit(DeviceFailed(str(exc), refused=True), message=str(exc),
                           attempt=attempt, **pose.where)
                return self._skip(pose, f"move refused: {exc}")
            except FakeFailed:
                raise  # the virtual cell broke inside: no retry can help (drivers.loopback)
            except DeviceError as exc:
                pose.retried = True  # need_move stays True if the move itself failed
                self._emit(DeviceFailed(str(exc)), message=str(exc), attempt=attempt,
                           **pose.where)
                self._reject(pose, f"device error: {exc}", attempt)
                time.sleep(s.retry_pause_s)
            except _Rejected as rejected:
                pose.retried = True
                self._reject(pose, str(rejected), attempt)
        return self._skip(pose, f"rejected {s.max_attempts} times; last: {pose.last_reason}")

    def _attempt(self, pose: _Pose, attempt: int) -> PoseOutcome:
        """Steps 1-5 once: move (when needed), settle, sample, check, then store; raises
        _Rejected (try again), _Skip, or a device's error."""
        if pose.need_move:
            with _timed(pose, "move_s"):
                self._move(pose.target, pose.where, attempt)
            pose.need_move = False
        detector = self._settle_step(pose, attempt)
        self._emit(Sampling(), attempt=attempt, **pose.where)
        with _timed(pose, "sample_s"):
            samples, n_faulted = self._sample()
        pose.retried = pose.retried or n_faulted > 0 or detector.faulted > 0
        check = self._check_step(pose, samples, n_faulted, attempt)
        flags = self._decide(pose, check, attempt)
        return self._store(pose, samples, check, flags, attempt)

    def _settle_step(self, pose: _Pose, attempt: int) -> SettleDetector:
        """Step 2: wait for the length and the joints to settle; _Rejected if they do not."""
        self._emit(Settling(), attempt=attempt, **pose.where)
        with _timed(pose, "settle_s"):
            settled, detector = self._settle()
        if not settled:
            std, ptp = detector.figures()
            raise _Rejected(
                f"did not settle within {self.settings.settle_timeout_s:g} s (length std "
                f"{std:.4f} mm, joint peak-to-peak {ptp:.3f} deg)"
            )
        return detector

    def _check_step(self, pose: _Pose, samples: list[Sample], n_faulted: int,
                    attempt: int) -> PoseCheck:
        """Step 4's figures and problems, told to the subscribers (`Sampled`)."""
        s = self.settings
        tolerance = s.attended_target_tolerance_deg if self.attended else s.target_tolerance_deg
        check = check_samples(samples, pose.target, s, tolerance)
        if samples:
            self._last_spread = check.length_spread_mm
        self._emit(Sampled(check, len(samples), n_faulted), attempt=attempt, **pose.where,
                   message=f"L = {check.length_mm:.4f} mm, spread "
                   f"{check.length_spread_mm:.4f} mm, {len(samples)} samples")
        return check

    def _decide(self, pose: _Pose, check: PoseCheck, attempt: int) -> PoseFlag:
        """Store or not: the operator's review (attended), else the checks alone. The
        flags a stored pose gets from it; _Rejected when it is taken again (after a move
        back to the target when it stands away from it: measuring there cannot help)."""
        if self.attended:
            if self._review(check, pose.where, attempt) is Reply.RETAKE:
                pose.need_move = check.off_target  # the operator (or the station) moves it
                pose.move_reasons = check.reasons if pose.need_move else ()
                raise _Rejected(with_operator_reason(check.problems,
                                                     "retake requested by the operator"))
            if check.warnings:
                return PoseFlag.OPERATOR_ACCEPTED | PoseFlag.LENGTH_UNSTABLE
            return PoseFlag.NONE
        if not check.ok:
            pose.need_move = check.off_target  # sent to the target again before the retry
            raise _Rejected("; ".join(check.problems))
        return PoseFlag.NONE

    def _store(self, pose: _Pose, samples: list[Sample], check: PoseCheck, flags: PoseFlag,
               attempt: int) -> PoseOutcome:
        """Step 5: the record with its flags, told to the subscribers (`Accepted`: the
        session subscriber writes it)."""
        if len(samples) < self.settings.n_samples:
            flags |= PoseFlag.FEW_SAMPLES
        if pose.retried or attempt > 1:
            flags |= PoseFlag.RETRIED
        if self.resumed and not self.summary.accepted:
            flags |= PoseFlag.RESUMED
        if self.reference[pose.index]:
            flags |= PoseFlag.REFERENCE
        record = make_record(pose.index, samples, check, flags, self.wall_offset_s)
        timing = PoseTiming(total_s=time.monotonic() - pose.started_s, **pose.timing)
        self._emit(Accepted(record, timing), attempt=attempt, **pose.where,
                   message=f"plan pose {pose.index}: L = {check.length_mm:.4f} mm, spread "
                   f"{check.length_spread_mm:.4f} mm, {len(samples)} samples")
        self.summary.accepted.append(pose.index)
        self.summary.timings.append(timing)
        return PoseOutcome.ACCEPTED

    def _reject(self, pose: _Pose, reason: str, attempt: int) -> None:
        pose.last_reason = reason
        self.summary.rejected += 1
        self._emit(Rejected((reason,)), attempt=attempt, **pose.where,
                   message=f"plan pose {pose.index}, attempt {attempt}: {reason}")

    def _skip(self, pose: _Pose, reason: str) -> PoseOutcome:
        self.summary.skipped[pose.index] = reason
        self._emit(Skipped(reason), **pose.where, message=pose_message(pose.index, reason))
        return PoseOutcome.SKIPPED

    # -- the operator ----------------------------------------------------------------------
    def _move(self, target: np.ndarray, where: dict, attempt: int) -> None:
        if self.mover is not None:
            self._emit(Moving(target), attempt=attempt, **where)
            timeout = self.settings.move_timeout_s
            if self.settings.approach_deg > 0:  # from below: backlash on one side
                self.mover.move_to([float(v) - self.settings.approach_deg for v in target],
                                   timeout_s=timeout)
            self.mover.move_to([float(v) for v in target], timeout_s=timeout)
            return
        self._begin_wait(Wait.MOVE)
        self._emit(AwaitingMove(target), attempt=attempt, **where,
                   message="move the robot to the target, then confirm")
        while True:
            answer = self._wait(Wait.MOVE)
            if answer.reply is Reply.MOVED:
                return
            if answer.reply is Reply.SKIP:
                raise _Skip(answer.reason)

    def _review(self, check: PoseCheck, where: dict, attempt: int) -> Reply:
        """Attended: ACCEPT or RETAKE (an accept of a pose with a hard problem is refused
        and counts as a retake); _Skip when the operator gives the pose up."""
        self._begin_wait(Wait.REVIEW)
        problems = "; ".join(check.problems) or "no problems"
        self._emit(AwaitingReview(check), attempt=attempt, **where,
                   message=f"review: L = {check.length_mm:.4f} mm, {problems}")
        while True:
            answer = self._wait(Wait.REVIEW)
            if answer.reply is Reply.RETAKE:
                return Reply.RETAKE
            if answer.reply is Reply.SKIP:  # the real reason (the checks) first, the operator's
                raise _Skip(with_operator_reason(check.problems,
                                                 answer.reason or "skipped by the operator"))
            if answer.reply is Reply.ACCEPT:
                if check.overridable:
                    return Reply.ACCEPT
                self._emit(Rejected(check.reasons), attempt=attempt, **where,
                           message="cannot accept: " + "; ".join(check.reasons))
                return Reply.RETAKE

    def _begin_wait(self, what: Wait) -> None:
        """Open a wait before announcing it, so an answer to the announcement is never
        dropped, and discard answers left over from an earlier wait (a double key press)."""
        self._waiting = what
        while True:
            try:
                stale = self._answers.get_nowait()
            except queue.Empty:
                return
            if stale.reply is Reply.STOP:
                raise _Stop()

    def _wait(self, what: Wait) -> Answer:
        self._waiting = what
        try:
            while True:
                if self._stop.is_set():
                    raise _Stop()
                try:
                    answer = self._answers.get(timeout=0.1)
                except queue.Empty:
                    continue
                if answer.reply is Reply.STOP:
                    raise _Stop()
                return answer
        finally:
            self._waiting = None

    # -- the devices -----------------------------------------------------------------------
    def _read(self) -> Sample:
        length = self.length.read_length()
        joints = self.joints.read_joints()
        fault = "; ".join(f for f in (length.fault, joints.fault) if f)
        return Sample(length.time_s, length.length_mm, joints.joints_deg, joints.cartesian_mm,
                      joints.time_s, length.faulted or joints.faulted, fault)

    def _settle(self) -> tuple[bool, SettleDetector]:
        s = self.settings
        detector = SettleDetector(s)
        deadline = time.monotonic() + s.settle_timeout_s
        while True:
            if detector.add(self._read()):
                return True, detector
            if time.monotonic() >= deadline:
                return False, detector

    def _sample(self) -> tuple[list[Sample], int]:
        s = self.settings
        good: list[Sample] = []
        faulted = 0
        max_reads = int(math.ceil(s.max_read_factor * s.n_samples))
        t0 = time.monotonic()
        for i in range(max_reads):
            if len(good) >= s.n_samples:
                break
            if s.sample_interval_s > 0 and i:
                pause = t0 + i * s.sample_interval_s - time.monotonic()
                if pause > 0:
                    time.sleep(pause)
            sample = self._read()
            if sample.faulted:
                faulted += 1
            else:
                good.append(sample)
        return good, faulted


@contextlib.contextmanager
def _timed(pose: _Pose, phase: str) -> Iterator[None]:
    """Add the time the block takes to `pose.timing[phase]` (s), whatever it raises."""
    started = time.monotonic()
    try:
        yield
    finally:
        pose.timing[phase] += time.monotonic() - started


def with_operator_reason(check_reasons: tuple[str, ...], operator_text: str) -> str:
    """An attempt's reason for the log: what the checks found, then the operator's word
    ("robot not at the target ...; retake requested by the operator")."""
    said = operator_text if "operator" in operator_text else f"operator: {operator_text}"
    return "; ".join((*check_reasons, said))


# -- the session subscriber ------------------------------------------------------------------

class SessionSubscriber:
    """Writes accepted poses to a `SessionWriter` at once and logs the other events whose
    kinds the session format lists (docs/session-format.md), under their kind's name and
    with the plan pose they are about."""

    LOGGED = frozenset({
        EventKind.RUN_STARTED, EventKind.REJECTED, EventKind.SKIPPED, EventKind.DEVICE_ERROR,
        EventKind.DEVICE_LOST, EventKind.DEVICE_BACK, EventKind.PAUSED, EventKind.RESUMED,
        EventKind.STOPPED, EventKind.RUN_FINISHED,
    })

    def __init__(self, writer) -> None:
        self.writer = writer

    def __call__(self, event: CollectEvent) -> None:
        if isinstance(event.payload, Accepted):
            self.writer.append_pose(event.payload.record)
        elif event.kind in self.LOGGED:
            self.writer.log_event(event.kind.value, event.message, event.time_s,
                                  plan_index=event.plan_index)
