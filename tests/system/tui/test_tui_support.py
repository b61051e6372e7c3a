"""Helpers for the TUI tests (no tests here): the app on the virtual cell, and waiting.

The virtual cell runs in the test's process and the app talks to its fakes over the real
transports (pty, loopback HTTP, UDP), exactly as `station tui --sim` does.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from pathlib import Path

from station.config.cell import load_config
from station.tui.app import StationApp
from station.tui.state import TuiOptions

TIME_SCALE = 0.01  # the virtual cell 100 times faster than life
# wait_for's timeouts are bounds for a hung app, not speed targets: a 2-core CI machine
# shared with other suites runs the app 3-5 times slower than a quiet one.
TIMEOUT_SLACK = 4.0


def sim_app(tmp_path: Path, poses: int, *, operator: str = "Test Operator",
            time_scale: float = TIME_SCALE, **options) -> StationApp:
    config = load_config(None)
    # sim.toml's 0.05 s indicator timeout is a quiet pty's; in the test's one process the
    # app's rendering and the 250 Hz EGM streamer hold the interpreter lock long enough
    # that four replies in a row came late on a clean CI run (the device test then failed)
    config = dataclasses.replace(
        config, indicator=dataclasses.replace(config.indicator, timeout_s=0.2))
    opts = TuiOptions(sim=True, seed=0, sessions_dir=tmp_path / "sessions",
                      time_scale=time_scale, plan_poses=poses, state_dir=tmp_path / "state",
                      **options)
    app = StationApp(config, opts)
    app.state.operator = operator
    return app


async def wait_for(pilot, predicate: Callable[[], bool], timeout_s: float, what: str) -> None:
    """Let the app run until predicate() is true; fail naming `what` after timeout_s (times
    TIMEOUT_SLACK: on a loaded machine)."""
    deadline = time.monotonic() + timeout_s * TIMEOUT_SLACK
    while not predicate():
        if time.monotonic() > deadline:  # what the app said meanwhile tells why
            shown = "; ".join(notifications(pilot.app)[-5:]) or "none"
            raise AssertionError(f"timed out after {timeout_s:g} s waiting for {what} "
                                 f"(on {type(pilot.app.screen).__name__}; notifications: "
                                 f"{shown}; status lines: {status_lines(pilot.app)})")
        await pilot.pause(0.05)


async def devices_ready(pilot, app: StationApp, timeout_s: float = 30.0) -> None:
    await wait_for(pilot, lambda: app.bench is not None and app.bench.ready() and
                   not app.screen.busy, timeout_s, "every device of the virtual cell to answer")


def status_lines(app: StationApp) -> str:
    """The screen's status and next-step lines as shown (what the operator would read)."""
    from textual.widgets import Static

    texts = [f"#{w.id}: {w.render()}" for w in app.screen.query(Static)
             if w.id and ("status" in w.id or "next" in w.id)]
    return " | ".join(texts) or "none"


def notifications(app: StationApp) -> list[str]:
    """Every notification text shown so far (title and message)."""
    return [f"{title}: {message}" for _, title, message in app.notified]


def collect_finished(app: StationApp) -> bool:
    screen = app.collect_screen
    return screen is not None and screen.dialogue.finished


async def press(pilot, *keys: str) -> None:
    """Press keys as `pilot.press` does (key events through the app's driver), without its
    wait for the process to go idle: with the virtual cell's fakes in this process it never
    does, and every key would cost two seconds."""
    from textual import events

    app = pilot.app
    for key in keys:
        char = key if len(key) == 1 else None
        if key == "space":
            char = " "
        event = events.Key(key, char)
        event.set_sender(app)
        app._driver.send_message(event)
        await pilot.pause(0.02)
