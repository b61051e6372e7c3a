"""The collection screen's dialogue with the operator, as one value.

`Dialogue` says what the procedure waits for (`Wait`: the move, the review, or nothing),
whether that wait has had its answer, whether a pose with a problem may still be accepted,
whether the station is moving the robot (key g), whether the run is paused, and how far
the session is (`Stage`). Its methods are the transitions, each returning a new value
(`hearing` the procedure's events, the others the operator's keys and the run's end),
and `allows(action)` is the rule of which keys make sense now. `Ending` is the rule of
when a session is complete once its run is over. No textual here: a unit test drives the
dialogue as the screen does (tests/unit/tui/test_collect_dialogue.py).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, replace

from station.collect.events import Accepted, AwaitingMove, AwaitingReview, Rejected, Skipped
from station.collect.procedure import CollectSummary, Wait

STOP_REQUESTED = "stop requested"  # the procedure's stop reason when stop() ended the run


class Stage(enum.Enum):
    """How far the session is."""

    RUNNING = "running"  # the procedure works through the plan
    OVER = "over"  # the run ended with plan poses missing: try again, finish, or abort
    CLOSED = "closed"  # the session file is closed: identify it, or back to setup
    ABORTED = "aborted"  # closed incomplete by the operator: resumable from setup


class Ending(enum.Enum):
    """What the end of a run makes of the session (`ending`)."""

    ABORTED = "aborted"  # the operator stopped it: closed incomplete, resumable
    COMPLETE = "complete"  # every plan pose is stored: closed complete
    MISSING = "missing"  # plan poses are missing: the operator chooses what next


def ending(summary: CollectSummary, n_missing: int) -> tuple[Ending, str]:
    """The rule of when a session is complete: what the run's end makes of it, and the
    word the progress panel shows (done, stopped, aborted, N not stored)."""
    aborted = summary.stopped and summary.stop_reason == STOP_REQUESTED
    label = ("aborted" if aborted else "stopped" if summary.stopped
             else f"{n_missing} not stored" if n_missing else "done")
    if aborted:
        return Ending.ABORTED, label
    return (Ending.MISSING if n_missing else Ending.COMPLETE), label


STAGE_OF = {Ending.ABORTED: Stage.ABORTED, Ending.COMPLETE: Stage.CLOSED,
            Ending.MISSING: Stage.OVER}


@dataclass(frozen=True)
class Dialogue:
    """Where the operator's dialogue with the procedure stands (module docstring)."""

    attended: bool = False  # the operator moves the robot (or lets the station) and reviews
    stage: Stage = Stage.RUNNING
    wait: Wait | None = None  # what the procedure waits for the operator to do
    answered: bool = False  # one answer per wait: a double key press must not carry over
    overridable: bool = True  # the pose under review may be accepted despite its problems
    moving_robot: bool = False  # the station moves the robot to the target (key g)
    paused: bool = False  # paused, or pausing after the current pose

    @property
    def running(self) -> bool:
        return self.stage is Stage.RUNNING

    @property
    def finished(self) -> bool:
        """The run is over (the session may still be open)."""
        return self.stage is not Stage.RUNNING

    @property
    def closed(self) -> bool:
        return self.stage in (Stage.CLOSED, Stage.ABORTED)

    @property
    def stopped(self) -> bool:
        """Aborted by the operator: closed incomplete, not identified from here."""
        return self.stage is Stage.ABORTED

    # -- transitions -------------------------------------------------------------------------
    def hearing(self, payload: object) -> Dialogue:
        """After an event of the procedure (its payload): a wait begins with the event that
        asks for it and ends with the pose's outcome."""
        if isinstance(payload, AwaitingMove):
            return self.awaiting(Wait.MOVE)
        if isinstance(payload, AwaitingReview):
            return self.awaiting(Wait.REVIEW, overridable=payload.overridable)
        if isinstance(payload, Accepted | Rejected | Skipped):
            return self.awaiting(None)
        return self

    def awaiting(self, wait: Wait | None, *, overridable: bool | None = None) -> Dialogue:
        """The procedure waits for `wait` (None: for nothing); it has no answer yet."""
        return replace(self, wait=wait, answered=False,
                       overridable=self.overridable if overridable is None else overridable)

    def can_answer(self, wait: Wait, procedure_waits: Wait | None) -> bool:
        """The screen and the procedure both wait for `wait`, and this wait has had no
        answer."""
        return self.wait is wait and not self.answered and procedure_waits is wait

    def answering(self) -> Dialogue:
        return replace(self, answered=True)

    def robot_moving(self, moving: bool) -> Dialogue:
        return replace(self, moving_robot=moving)

    def with_paused(self, paused: bool) -> Dialogue:
        return replace(self, paused=paused)

    def run_over(self, end: Ending) -> Dialogue:
        """The run ended (`ending`): no wait any more."""
        return replace(self, stage=STAGE_OF[end], wait=None)

    def failed(self) -> Dialogue:
        """The run stopped on an error: the session is closed with what it stored."""
        return replace(self, stage=Stage.CLOSED)

    def aborted(self) -> Dialogue:
        """Closed incomplete by the operator after the run was over."""
        return replace(self, stage=Stage.ABORTED)

    def finished_without_missing(self) -> Dialogue:
        """The operator closed the session without its missing poses."""
        return replace(self, stage=Stage.CLOSED)

    def again(self) -> Dialogue:
        """A new run for the missing poses."""
        return replace(self, stage=Stage.RUNNING)

    # -- keys --------------------------------------------------------------------------------
    def allows(self, action: str) -> bool:
        """Whether the key of `action` makes sense now (shown, and working)."""
        running, attended = self.running, self.attended
        if action == "accept":  # a pose with a hard problem cannot be accepted: no key
            return running and attended and self.wait is Wait.REVIEW and self.overridable
        if action == "retake":
            return running and attended and self.wait is Wait.REVIEW
        if action == "skip":
            return running and attended and self.wait is not None
        if action in ("go", "moved"):
            return running and attended and self.wait is Wait.MOVE
        if action in ("pause", "resume"):
            return running and (action == "resume") == self.paused
        if action == "abort":
            return self.stage in (Stage.RUNNING, Stage.OVER)
        if action in ("again", "finish"):
            return self.stage is Stage.OVER
        if action == "identify":
            return self.stage is Stage.CLOSED
        if action == "setup":
            return self.closed
        return True
