"""Resume and abort as issue 25 wants them, on the virtual cell:

- resuming shows what will happen (poses stored, poses left, the next pose) and moves
  nothing before a yes; a no leaves the session file byte for byte as it was;
- the resumed collection numbers poses as the plan does, from 1 ("pose 23 of 32");
- the abort question pauses the collection while it is open.
"""

from __future__ import annotations

import asyncio
import hashlib

import numpy as np
import pytest

from station.session import read_session
from station.tui.screens.collect import CollectScreen
from station.tui.screens.resume_confirm import ResumeConfirmScreen
from station.tui.screens.setup import SetupScreen
from tests.system.tui.test_tui_support import (
    collect_finished,
    devices_ready,
    press,
    sim_app,
    wait_for,
)

pytestmark = pytest.mark.system
POSES = 32


def digest(path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


async def collect_some_then_abort(pilot, app, at_least: int) -> CollectScreen:
    await devices_ready(pilot, app)
    await press(pilot, "f5")
    await wait_for(pilot, lambda: app.run_ is not None and app.run_.writer.n_poses >= at_least,
                   60, f"{at_least} poses stored")
    screen = app.collect_screen
    await press(pilot, "x")
    await wait_for(pilot, lambda: type(app.screen).__name__ == "ConfirmScreen", 5, "the question")
    await press(pilot, "y")
    await wait_for(pilot, lambda: collect_finished(app) and screen.dialogue.closed, 30, "the abort")
    return screen


def test_resume_says_what_will_happen_and_waits_for_yes(tmp_path):
    asyncio.run(_resume(tmp_path))


async def _resume(tmp_path):
    app = sim_app(tmp_path, poses=POSES)
    async with app.run_test(size=(80, 24)) as pilot:
        await collect_some_then_abort(pilot, app, 5)
        aborted = app.run_
        path = app.state.session_path
        partial = read_session(path)
        done = sorted(int(i) for i in partial.poses.plan_index)
        following = next(i for i in range(POSES) if i not in done)
        before = digest(path)

        async def offer() -> ResumeConfirmScreen:
            await press(pilot, "f3")
            await wait_for(pilot, lambda: bool(getattr(app.screen, "infos", None)), 10,
                           "the sessions")
            await press(pilot, "enter")
            await wait_for(pilot, lambda: isinstance(app.screen, ResumeConfirmScreen)
                           and bool(app.screen.query("#resume-detail")), 10,
                           "the resume question")
            return app.screen

        # awaited: a key pressed while the screens are changing went to the one leaving
        await app.pop_screen()
        await pilot.pause(0.05)
        dialog = await offer()
        text = str(dialog.query_one("#resume-detail").render())
        assert f"{len(done)} of {POSES} poses stored, {POSES - len(done)} left" in text
        assert f"Next: pose {following + 1} of {POSES} (plan index {following})" in text
        assert "moves the robot to that pose as soon as you say yes" in text
        await press(pilot, "n")
        await pilot.pause(0.5)
        assert isinstance(app.screen, SetupScreen) and app.run_ is aborted  # none opened
        assert digest(path) == before  # asked, answered no: the file is as it was
        await offer()
        await press(pilot, "y")
        def log_text() -> str:
            return "\n".join(str(line.text) for line in app.screen.query_one("#log").lines)

        # the pose is in the file before its line reaches the screen's log (a message)
        await wait_for(pilot, lambda: isinstance(app.screen, CollectScreen)
                       and app.run_ is not None and app.run_.writer.n_poses > len(done)
                       and "stored pose" in log_text(), 60, "the first resumed pose")
        screen = app.screen
        title = str(screen.query_one("#pose-title").render())
        counts = str(screen.query_one("#progress-line").render())
        assert f"of {POSES}" in title and f"of {POSES}" in counts  # the plan's total
        log = log_text()
        assert f"stored pose {following + 1}:" in log  # the plan's numbering, 1-based
        assert "stored pose 1:" not in log
        await wait_for(pilot, lambda: collect_finished(app), 90, "the rest of the plan")
    session = read_session(path)
    assert session.complete and sorted(np.asarray(session.poses.plan_index).tolist()) == \
        list(range(POSES))


def test_the_abort_question_pauses_the_collection(tmp_path):
    asyncio.run(_abort_pauses(tmp_path))


async def _abort_pauses(tmp_path):
    app = sim_app(tmp_path, poses=POSES)
    async with app.run_test(size=(80, 24)) as pilot:
        await devices_ready(pilot, app)
        await press(pilot, "f5")
        await wait_for(pilot, lambda: app.run_ is not None and app.run_.writer.n_poses >= 3, 60,
                       "three poses stored")
        run = app.run_
        await press(pilot, "x")
        await wait_for(pilot, lambda: type(app.screen).__name__ == "ConfirmScreen", 5,
                       "the question")
        held = run.writer.n_poses
        await pilot.pause(2.0)  # several poses' time at this speed
        assert run.writer.n_poses <= held + 1  # only the pose under way was finished
        assert run.collector.paused
        await press(pilot, "n")  # no: it goes on by itself
        await wait_for(pilot, lambda: run.writer.n_poses > held + 2, 30, "the run going on")
        assert not run.collector.paused
        await press(pilot, "x")
        await wait_for(pilot, lambda: type(app.screen).__name__ == "ConfirmScreen", 5,
                       "the question again")
        stopped_at = run.writer.n_poses
        await press(pilot, "y")
        await wait_for(pilot, lambda: collect_finished(app), 30, "the abort")
        path = app.state.session_path
    session = read_session(path)
    assert not session.complete and session.n_poses <= stopped_at + 1
