"""The TUI against the CLI on the virtual cell: the robot time of the same plan.

The TUI (`station tui --sim`, driven headless by textual's `App.run_test`: F5 plans and
collects `poses` poses unattended) and then `station collect --plan` with the plan the
TUI's session stored, `--sim --unattended` on the same seed and time scale. Both start
the virtual cell in its own process. The robot time of each is the time between its
session's `run_started` and `run_finished` events (moves, settling, sampling and the
station's overhead per pose), divided by the time scale: the robot's seconds.
"""

from __future__ import annotations

import csv
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import Any

from station.session import read_session


def session_robot_time_s(path: Path, time_scale: float) -> float:
    """run_started to run_finished of the session at `path`, in the robot's seconds."""
    events = read_session(path).events
    started = [e.time_s for e in events if e.kind == "run_started"]
    finished = [e.time_s for e in events if e.kind == "run_finished"]
    if not started or not finished:
        raise RuntimeError(f"{path}: no run_started / run_finished events")
    return (finished[-1] - started[0]) / time_scale


# The TUI's half runs in a process of its own, as a user starts it: a benchmark sits below
# the front ends and imports none of them (tests/unit/test_layering.py).
TUI_COLLECT = """
import asyncio, sys, time
from pathlib import Path
from station.config.cell import load_config
from station.tui.app import StationApp
from station.tui.state import TuiOptions

tmp, poses, seed, time_scale, timeout_s = (Path(sys.argv[1]), int(sys.argv[2]),
                                           int(sys.argv[3]), float(sys.argv[4]),
                                           float(sys.argv[5]))


async def collect():
    app = StationApp(load_config(None), TuiOptions(
        sim=True, seed=seed, sessions_dir=tmp / "sessions", time_scale=time_scale,
        plan_poses=poses, state_dir=tmp / "state"))
    app.state.operator = "bench"
    async with app.run_test(size=(100, 30)) as pilot:
        async def until(predicate, what):
            deadline = time.monotonic() + timeout_s
            while not predicate():
                if time.monotonic() > deadline:
                    raise RuntimeError(f"TUI: timed out waiting for {what}")
                await pilot.pause(0.05)

        await until(lambda: app.bench is not None and app.bench.ready()
                    and not app.screen.busy, "the devices")
        await pilot.press("f5")  # the fakes are another process: the app goes idle
        await until(lambda: app.collect_screen is not None and app.collect_screen.finished,
                    "the collection")
        path = app.state.session_path
        await app.action_quit()
    print(path)


asyncio.run(collect())
"""


def _tui(tmp: Path, poses: int, seed: int, time_scale: float, timeout_s: float) -> Path:
    """The TUI's collection of `poses` poses (TUI_COLLECT in its own process): its session."""
    done = subprocess.run([sys.executable, "-c", TUI_COLLECT, str(tmp), str(poses), str(seed),
                           f"{time_scale:g}", f"{timeout_s:g}"], capture_output=True,
                          text=True, timeout=timeout_s + 60)
    if done.returncode != 0:
        raise RuntimeError(f"the TUI's collection failed: {done.stderr.strip()[-300:]}")
    return Path(done.stdout.strip().splitlines()[-1])


def _plan_csv(session: Path, out: Path) -> Path:
    joints = read_session(session).plan_joints_deg
    with out.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["index", "q1", "q2", "q3", "q4", "q5", "q6"])
        for i, q in enumerate(joints):
            w.writerow([i, *(f"{v:.9g}" for v in q)])
    return out


def compare(poses: int = 120, seed: int = 0, time_scale: float = 0.25,
            timeout_s: float = 900.0, keep: Path | None = None) -> dict[str, Any]:
    """Robot time of the TUI's collection and the CLI's of the same plan (module docstring);
    `keep`: a folder to leave both sessions in."""
    with tempfile.TemporaryDirectory(prefix="bench-tui-") as name:
        tmp = Path(name) if keep is None else Path(keep)
        tmp.mkdir(parents=True, exist_ok=True)
        tui_session = _tui(tmp, poses, seed, time_scale, timeout_s)
        tui_s = session_robot_time_s(tui_session, time_scale)
        plan = _plan_csv(tui_session, tmp / "plan.csv")
        cli_session = tmp / "cli.h5"
        # the command line as a user runs it (a benchmark sits below the front ends)
        code = subprocess.run([sys.executable, "-m", "station.cli", "collect", "--plan",
                               str(plan), "--sim", "--seed", str(seed), "--unattended",
                               "--time-scale", f"{time_scale:g}", "--out", str(cli_session)],
                              capture_output=True, text=True).returncode
        if code != 0:
            raise RuntimeError(f"station collect exited {code}")
        cli_s = session_robot_time_s(cli_session, time_scale)
    return {"poses": poses, "seed": seed, "time_scale": time_scale, "tui_robot_time_s": tui_s,
            "cli_robot_time_s": cli_s, "ratio": tui_s / cli_s}
