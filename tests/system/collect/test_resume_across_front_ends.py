"""A session started in one front end is finished in the other: the TUI's on a
real-cell-style configuration (the virtual cell's fakes at its addresses) by `station
collect --resume --config`, and the CLI's by the TUI. Each ends with every plan pose once."""

from __future__ import annotations

import asyncio
import io
import socket

import numpy as np
import pytest

from station.cli import main
from station.config.cell import load_config
from station.plan.design import PlanSettings, make_plan, write_plan
from station.run.sim_cell import sim_settings
from station.session import read_session
from station.sim.cell import VirtualCell
from station.tui.app import StationApp
from station.tui.screens.collect import CollectScreen
from station.tui.screens.resume_confirm import ResumeConfirmScreen
from station.tui.state import TuiOptions
from tests.system.tui.test_tui_support import (
    collect_finished,
    devices_ready,
    press,
    sim_app,
    wait_for,
)

pytestmark = pytest.mark.system


def assert_every_plan_pose_once(path, n: int) -> None:
    session = read_session(path)
    assert session.complete
    assert sorted(np.asarray(session.poses.plan_index, int).tolist()) == list(range(n))


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def real_cell_toml(tmp_path, cell: VirtualCell, egm_port: int):
    """A cell file like fixtures/cells/irb120-cell.toml, its addresses the fakes'."""
    path = tmp_path / "bench-cell.toml"
    path.write_text(
        '[cell]\nname = "bench cell"\nrobot = "irb120"\n'
        '[identity]\nrobot_serial = "120-bench"\n'
        f'[indicator]\nport = "{cell.device_path}"\nregister_map = "generic-float32"\n'
        'timeout_s = 0.05\nretries = 3\ninter_frame_s = 0.0002\n'
        f'[rws]\nurl = "{cell.rws_url}"\nrw = 6\npoll_s = 0.005\n'
        f'[egm]\nport = {egm_port}\nhost = "127.0.0.1"\n[joints]\nsource = "egm"\n'
        '[geometry]\nanchor_mm = [400.0, -300.0, 0.0]\nhook_mm = [25.0, 0.0, 45.0]\n'
        'cable_zero_mm = -50.0\ncable_range_mm = [100.0, 1000.0]\n'
        '[collect]\nsettle_window_s = 0.003\nretry_pause_s = 0.002\nsettle_min_readings = 3\n'
        'n_samples = 6\nmin_samples = 4\n',
        encoding="utf-8")
    return path


def test_a_tui_session_on_a_real_cell_config_is_finished_by_station_collect(tmp_path):
    cell = VirtualCell(sim_settings(load_config(None), seed=1, time_scale=0.01))
    egm_port = free_udp_port()
    cell.start(egm_port)  # streams EGM to the port the cell file names
    try:
        toml = real_cell_toml(tmp_path, cell, egm_port)
        path = asyncio.run(_tui_collects_three_poses_and_aborts(tmp_path, toml))
        assert not read_session(path).complete
        assert main(["collect", "--resume", "--out", str(path), "--config", str(toml)]) == 0
    finally:
        cell.stop()
    assert_every_plan_pose_once(path, 32)


async def _tui_collects_three_poses_and_aborts(tmp_path, toml):
    options = TuiOptions(config_path=toml, sessions_dir=tmp_path / "sessions",
                         state_dir=tmp_path / "state", plan_poses=32)
    app = StationApp(load_config(toml), options)
    app.state.operator = "Test Operator"
    async with app.run_test(size=(80, 24)) as pilot:
        await devices_ready(pilot, app)
        await press(pilot, "f5")
        await wait_for(pilot, lambda: isinstance(app.screen, CollectScreen), 30, "collection")
        await wait_for(pilot, lambda: app.run_.writer.n_poses >= 3, 30, "three poses")
        await press(pilot, "x")
        await pilot.pause(0.05)
        await press(pilot, "y")
        await wait_for(pilot, lambda: collect_finished(app) and app.screen.dialogue.closed, 20,
                       "the abort")
        return app.state.session_path


def test_a_cli_session_is_finished_in_the_tui(tmp_path, monkeypatch):
    plan = tmp_path / "plan.csv"
    write_plan(make_plan(PlanSettings(n=30, seed=0), compare_random=False).joints_deg[:8], plan)
    path = tmp_path / "sessions" / "cli.h5"
    path.parent.mkdir()
    # attended at the terminal: two poses moved to (the prompt jogs the virtual robot) and
    # accepted, then q
    monkeypatch.setattr("sys.stdin", io.StringIO("\n\n\n\nq\n"))
    assert main(["collect", "--sim", "--seed", "0", "--time-scale", "0.01", "--plan", str(plan),
                 "--out", str(path)]) == 1  # stopped: done, but not complete
    assert read_session(path).n_poses == 2
    asyncio.run(_tui_resumes(tmp_path, path))
    assert_every_plan_pose_once(path, 8)


async def _tui_resumes(tmp_path, path):
    app = sim_app(tmp_path, poses=32)
    async with app.run_test(size=(80, 24)) as pilot:
        await devices_ready(pilot, app)
        await press(pilot, "f3")
        await wait_for(pilot, lambda: bool(getattr(app.screen, "infos", None)), 10,
                       "the recent sessions")
        await press(pilot, "enter")
        # issue 25: the TUI says what resuming will do and waits for a yes before it moves
        await wait_for(pilot, lambda: isinstance(app.screen, ResumeConfirmScreen), 30,
                       "the question before the robot moves")
        await press(pilot, "y")
        await wait_for(pilot, lambda: isinstance(app.screen, CollectScreen), 30,
                       "the resumed collection")
        await wait_for(pilot, lambda: collect_finished(app), 60, "the resumed collection")
        assert app.screen.dialogue.closed
