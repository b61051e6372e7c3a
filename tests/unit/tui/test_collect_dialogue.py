"""The collection screen's dialogue with the operator, driven as the screen drives it,
without textual: which keys make sense at each step, one answer per wait, and the rule
of when a session is complete."""

from __future__ import annotations

import numpy as np
import pytest

from station.collect.events import AwaitingMove, AwaitingReview, Moving, Rejected, Skipped
from station.collect.procedure import CollectSummary, Wait
from station.collect.samples import PoseCheck
from station.tui.collect_dialogue import STOP_REQUESTED, Dialogue, Ending, Stage, ending

KEYS = ("accept", "retake", "skip", "go", "moved", "pause", "resume", "abort", "again",
        "finish", "identify", "setup")


def shown(dialogue: Dialogue) -> set[str]:
    return {key for key in KEYS if dialogue.allows(key)}


def test_attended_move_then_review():
    d = Dialogue(attended=True)
    assert shown(d) == {"pause", "abort"}
    d = d.awaiting(Wait.MOVE)
    assert shown(d) == {"skip", "go", "moved", "pause", "abort"}
    assert d.can_answer(Wait.MOVE, Wait.MOVE)
    assert not d.can_answer(Wait.MOVE, None)  # the procedure no longer waits: no answer
    assert not d.can_answer(Wait.REVIEW, Wait.REVIEW)
    d = d.answering()
    assert not d.can_answer(Wait.MOVE, Wait.MOVE)  # a double key press does not carry over
    d = d.awaiting(Wait.REVIEW, overridable=True)
    assert shown(d) == {"accept", "retake", "skip", "pause", "abort"}
    assert d.can_answer(Wait.REVIEW, Wait.REVIEW)


def test_the_procedures_events_open_and_close_the_waits():
    check = PoseCheck(("robot not at the target",), (), 433.2, 0.01, np.zeros(6),
                      np.full(6, 0.001), 0.004, None, None)
    d = Dialogue(attended=True).hearing(AwaitingMove(np.zeros(6)))
    assert d.wait is Wait.MOVE and not d.answered
    d = d.answering().hearing(Moving(np.zeros(6)))
    assert d.wait is Wait.MOVE and d.answered  # other events leave the wait as it is
    d = d.hearing(AwaitingReview(check))
    assert d.wait is Wait.REVIEW and not d.answered and not d.overridable
    assert d.hearing(Rejected(("spread",))).wait is None
    assert d.hearing(Skipped("cable rubs")).wait is None


def test_a_pose_that_cannot_be_accepted_has_no_accept_key():
    d = Dialogue(attended=True).awaiting(Wait.REVIEW, overridable=False)
    assert "accept" not in shown(d) and {"retake", "skip"} <= shown(d)
    assert not d.awaiting(None).overridable  # kept until the next review says otherwise


def test_unattended_offers_no_answers():
    d = Dialogue(attended=False).awaiting(Wait.REVIEW)
    assert shown(d) == {"pause", "abort"}


def test_paused_shows_continue_instead_of_pause():
    d = Dialogue().with_paused(True)
    assert "resume" in shown(d) and "pause" not in shown(d)


def test_the_moving_robot_is_remembered_apart_from_the_wait():
    d = Dialogue(attended=True).awaiting(Wait.MOVE).robot_moving(True)
    assert d.moving_robot and d.awaiting(None).moving_robot
    assert not d.robot_moving(False).moving_robot


@pytest.mark.parametrize(("stopped", "reason", "missing", "end", "label"), [
    (False, "", 0, Ending.COMPLETE, "done"),
    (False, "", 3, Ending.MISSING, "3 not stored"),
    (True, STOP_REQUESTED, 5, Ending.ABORTED, "aborted"),
    (True, "3 poses in a row were skipped; check the devices", 4, Ending.MISSING, "stopped"),
    (True, "3 poses in a row were skipped; check the devices", 0, Ending.COMPLETE, "stopped"),
])
def test_when_a_session_is_complete(stopped, reason, missing, end, label):
    summary = CollectSummary(stopped=stopped, stop_reason=reason)
    assert ending(summary, missing) == (end, label)


def test_the_keys_after_the_run():
    d = Dialogue(attended=True).awaiting(Wait.MOVE)
    over = d.run_over(Ending.MISSING)
    assert over.stage is Stage.OVER and over.wait is None and over.finished
    assert shown(over) == {"abort", "again", "finish"}
    assert shown(over.again()) == {"pause", "abort"}
    closed = over.finished_without_missing()
    assert shown(closed) == {"identify", "setup"} and closed.closed and not closed.stopped
    aborted = over.aborted()
    assert shown(aborted) == {"setup"} and aborted.stopped
    assert shown(d.run_over(Ending.ABORTED)) == {"setup"}
    assert shown(d.run_over(Ending.COMPLETE)) == {"identify", "setup"}
    assert shown(d.failed()) == {"identify", "setup"}  # closed with what it stored
