"""The collection procedure in memory: scripted length and joint sources and a recording
mover (in the spirit of PyMeasure's expected-protocol fakes), one test per branch of a
pose attempt. No sockets, no threads, no sleeping: each runs in milliseconds."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
import pytest

from drivers.errors import DeviceError
from station.collect.events import Accepted, CollectEvent, EventKind
from station.collect.procedure import Collector
from station.collect.settings import CollectSettings
from station.collect.sources import JointReading, LengthReading, MoveRefused
from station.session.schema import PoseFlag

PLAN = np.array([[0.0, -10.0, 10.0, 0.0, 30.0, 0.0], [20.0, 0.0, 5.0, 10.0, 40.0, 5.0],
                 [-20.0, 10.0, -5.0, -10.0, 50.0, -5.0], [5.0, 5.0, 5.0, 5.0, 35.0, 5.0]])
# small windows: 3 readings 0.02 s apart settle, 5 samples make a pose
SETTINGS = CollectSettings(settle_window_s=0.02, settle_min_readings=3, n_samples=5,
                           min_samples=3, retry_pause_s=0.0, max_consecutive_skips=2)


class Clock:
    """The sources' time, s: 10 ms per reading."""

    def __init__(self) -> None:
        self.now_s = 0.0

    def tick(self) -> float:
        self.now_s += 0.01
        return self.now_s


class Robot:
    """Where the robot stands; the mover puts it there, the joint source reads it."""

    def __init__(self) -> None:
        self.joints_deg = np.zeros(6)


class RecordingMover:
    """Records every move; `script` answers each call in turn: None = arrive at the
    target, an array = arrive that far off it, an exception = raise it."""

    def __init__(self, robot: Robot, script: list | None = None) -> None:
        self.robot = robot
        self.script = list(script or [])
        self.moves: list[np.ndarray] = []

    def move_to(self, joints_deg, timeout_s: float = 60.0) -> None:
        self.moves.append(np.array(joints_deg, float))
        answer = self.script.pop(0) if self.script else None
        if isinstance(answer, BaseException):
            raise answer
        self.robot.joints_deg = np.array(joints_deg, float) + (0.0 if answer is None else answer)


class ScriptedLength:
    """500 mm with a 1 um ripple; `fail_at`: read numbers (1-based) that raise DeviceError."""

    def __init__(self, clock: Clock, fail_at: tuple[int, ...] = ()) -> None:
        self.clock = clock
        self.fail_at = set(fail_at)
        self.reads = 0

    def read_length(self) -> LengthReading:
        self.reads += 1
        if self.reads in self.fail_at:
            raise DeviceError("indicator: no reply within 0.05 s after 4 attempts")
        return LengthReading(self.clock.tick(), 500.0 + 0.001 * (self.reads % 3))


class ScriptedJoints:
    def __init__(self, clock: Clock, robot: Robot) -> None:
        self.clock = clock
        self.robot = robot

    def read_joints(self) -> JointReading:
        return JointReading(self.clock.now_s, self.robot.joints_deg.copy(), None)


def cell(script: list | None = None, fail_at: tuple[int, ...] = (), attended: bool = False,
         plan: np.ndarray = PLAN[:1], settings: CollectSettings = SETTINGS):
    """A collector on the in-memory cell and the list its events go to."""
    clock, robot = Clock(), Robot()
    mover = None if attended else RecordingMover(robot, script)
    collector = Collector(plan, ScriptedLength(clock, fail_at), ScriptedJoints(clock, robot),
                          mover, settings)
    events: list[CollectEvent] = []
    collector.subscribe(events.append)
    return collector, mover, robot, events


def kinds(events: list[CollectEvent], *wanted: EventKind) -> list[EventKind]:
    return [e.kind for e in events if e.kind in wanted]


def test_a_pose_not_at_its_target_is_moved_again_and_stored():
    off = np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0])  # 0.5 deg off; the tolerance is 0.05
    collector, mover, _, events = cell(script=[off, None])
    summary = collector.run()
    assert summary.accepted == [0] and summary.rejected == 1
    assert len(mover.moves) == 2 and np.allclose(mover.moves[1], PLAN[0])  # sent again
    rejected = next(e for e in events if e.kind == EventKind.REJECTED)
    assert "not at the target (q2 off by 0.500 deg" in rejected.payload.reasons[0]
    record = next(e.payload.record for e in events if isinstance(e.payload, Accepted))
    assert record.flags & PoseFlag.RETRIED
    assert np.allclose(record.joints_deg, PLAN[0])


def test_a_refused_move_skips_the_pose_at_once():
    collector, mover, _, events = cell(script=[MoveRefused("q2 outside the axis limits")],
                                       plan=PLAN[:2])
    summary = collector.run()
    assert summary.skipped == {0: "move refused: q2 outside the axis limits"}
    assert summary.accepted == [1] and summary.rejected == 0
    assert len(mover.moves) == 2  # pose 0 tried once (no retry can help), then pose 1
    failed = next(e for e in events if e.kind == EventKind.DEVICE_ERROR)
    assert failed.payload.refused


def test_consecutive_skips_stop_the_run():
    refusals = [MoveRefused("unreachable") for _ in PLAN]
    collector, mover, _, events = cell(script=refusals, plan=PLAN)
    summary = collector.run()
    assert summary.stopped and sorted(summary.skipped) == [0, 1]  # max_consecutive_skips 2
    assert "2 poses in a row were skipped" in summary.stop_reason
    assert len(mover.moves) == 2 and summary.accepted == []
    assert kinds(events, EventKind.STOPPED, EventKind.RUN_FINISHED) == [EventKind.STOPPED,
                                                                        EventKind.RUN_FINISHED]


def test_a_device_error_mid_sampling_rejects_the_attempt_and_the_retry_is_stored():
    # reads 1-3 settle, 4-8 sample: the indicator fails on read 6, in the middle
    collector, mover, _, events = cell(fail_at=(6,))
    summary = collector.run()
    assert summary.accepted == [0] and summary.rejected == 1
    assert kinds(events, EventKind.DEVICE_ERROR, EventKind.REJECTED, EventKind.ACCEPTED) == [
        EventKind.DEVICE_ERROR, EventKind.REJECTED, EventKind.ACCEPTED]
    rejected = next(e for e in events if e.kind == EventKind.REJECTED)
    assert rejected.payload.reasons[0].startswith("device error: indicator: no reply")
    assert len(mover.moves) == 1  # the move had succeeded: the pose is not moved again
    record = next(e.payload.record for e in events if isinstance(e.payload, Accepted))
    assert record.flags & PoseFlag.RETRIED and record.n_samples == 5


def operator(collector: Collector, robot: Robot,
             reviews: list[str]) -> Callable[[CollectEvent], None]:
    """Attended: jog the robot to each target, and answer the reviews in turn."""

    def answer(event: CollectEvent) -> None:
        if event.kind == EventKind.AWAITING_MOVE:
            robot.joints_deg = np.array(event.payload.target_deg, float)
            collector.confirm_moved()
        elif event.kind == EventKind.AWAITING_REVIEW:
            {"accept": collector.accept, "retake": collector.retake}[reviews.pop(0)]()

    return answer


def test_the_operator_retakes_a_pose_and_then_accepts_it():
    collector, _, robot, events = cell(attended=True)
    collector.subscribe(operator(collector, robot, ["retake", "accept"]))
    summary = collector.run()
    assert summary.accepted == [0] and summary.rejected == 1
    assert kinds(events, EventKind.AWAITING_MOVE) == [EventKind.AWAITING_MOVE]  # not moved again
    assert len(kinds(events, EventKind.AWAITING_REVIEW)) == 2
    rejected = next(e for e in events if e.kind == EventKind.REJECTED)
    assert rejected.payload.reasons[0].endswith("retake requested by the operator")


def test_every_attempt_failing_skips_the_pose_with_the_last_reason():
    collector, mover, _, _ = cell(fail_at=(1, 2, 3))  # each attempt's first read fails
    summary = collector.run()
    assert summary.rejected == 3 and len(mover.moves) == 1
    assert summary.skipped[0].startswith("rejected 3 times; last: device error")


@pytest.mark.parametrize("payload_kind", list(EventKind))
def test_every_kind_has_one_payload_type(payload_kind):
    from station.collect.events import PAYLOADS

    assert PAYLOADS[payload_kind].KIND is payload_kind


def test_attended_retake_off_target_asks_for_the_move_again():
    """Retaking a pose the robot is far from re-measures nothing: it waits for the move."""
    collector, _, robot, events = cell(attended=True)
    moves = []

    def answer(event: CollectEvent) -> None:
        if event.kind == EventKind.AWAITING_MOVE:
            moves.append(event)
            target = np.array(event.payload.target_deg, float)
            # first time the operator leaves the robot 106 deg away, then jogs it there
            robot.joints_deg = target + (np.array([106.0, 0, 0, 0, 0, 0]) if len(moves) == 1
                                         else 0.0)
            collector.confirm_moved()
        elif event.kind == EventKind.AWAITING_REVIEW:
            assert event.payload.overridable == (len(moves) > 1)
            collector.retake() if len(moves) == 1 else collector.accept()

    collector.subscribe(answer)
    summary = collector.run()
    assert summary.accepted == [0]
    assert len(moves) == 2  # retake at the wrong place: asked to move it again
