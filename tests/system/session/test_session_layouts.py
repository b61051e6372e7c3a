"""Sessions carry their cell: the recordings' layouts are read, and every front end's
identification of a session takes the hook offset from the session's cell."""

from __future__ import annotations

import asyncio
import json
import shutil

import pytest
from textual.widgets import Select

from station.config.cell import load_config
from station.config.session import read_session_config
from station.tui.app import StationApp
from station.tui.screens.identify import IdentifyScreen, calibration_path
from station.tui.state import TuiOptions
from tests.cli import station
from tests.conftest import RECORDINGS
from tests.system.tui.test_tui_support import press, wait_for

pytestmark = pytest.mark.system

CELL_HOOK_MM = (25.0, 0.0, 45.0)
# the recording predates [geometry] *_sigma_mm: its cell reads with the defaults
CELL_SIGMA_MM = {"anchor_mm": 10.0, "hook_mm": 5.0, "cable_zero_mm": 5.0}


def test_the_recordings_layouts_are_read():
    sim = read_session_config(RECORDINGS / "sim_irb120_seed0.h5")
    assert sim.layout == "cli" and sim.cell is not None
    assert sim.cell.geometry.hook_mm == CELL_HOOK_MM
    assert sim.sim is not None and sim.sim.seed == 0 and sim.mode == "unattended"
    imported = read_session_config(RECORDINGS / "robotcali_120.h5")
    assert imported.layout == "import" and imported.cell is None
    assert imported.source["file"] == "robotcali_120.csv"


def test_station_identify_takes_the_hook_from_the_session_and_says_so(tmp_path):
    out = tmp_path / "cal.json"
    result = station("identify", RECORDINGS / "sim_irb120_seed0.h5", "--method", "lm",
                     "--cv", "0", "--out", out)
    assert result.returncode == 0, result.stderr
    assert "hook 25, 0, 45 mm (the session's cell)" in result.stdout
    assert json.loads(out.read_text())["settings"]["hook_mm"] == list(CELL_HOOK_MM)
    assert json.loads(out.read_text())["settings"]["geometry_sigma"] == CELL_SIGMA_MM
    given = station("identify", RECORDINGS / "sim_irb120_seed0.h5", "--method", "lm", "--cv",
                    "0", "--hook", "0,0,0", "--anchor-sigma", "3", "--out", out)
    assert given.returncode == 0, given.stderr
    assert "hook 0, 0, 0 mm (--hook)" in given.stdout
    # --anchor-sigma overrides the cell's anchor sigma only
    assert json.loads(out.read_text())["settings"]["geometry_sigma"] == {
        **CELL_SIGMA_MM, "anchor_mm": 3.0}


def test_the_tui_identifies_a_cli_session_with_the_cells_hook(tmp_path):
    asyncio.run(_tui_identifies_a_cli_session(tmp_path))


async def _tui_identifies_a_cli_session(tmp_path):
    session = tmp_path / "cli-session.h5"
    shutil.copy(RECORDINGS / "sim_irb120_seed0.h5", session)
    options = TuiOptions(sessions_dir=tmp_path / "sessions", state_dir=tmp_path / "state")
    app = StationApp(load_config(None), options, first_screen=IdentifyScreen)
    app.state.session_path = session
    async with app.run_test(size=(100, 30)) as pilot:
        await wait_for(pilot, lambda: app.screen.n_poses == 120, 10, "the session read")
        app.screen.query_one("#method", Select).value = "lm"
        await pilot.pause()
        await press(pilot, "r")
        await wait_for(pilot, lambda: app.state.calibration is not None and
                       not app.screen.running, 60, "the calibration")
        summary = str(app.screen.query_one("#id-summary").render())
    assert app.state.identify_settings.hook_mm == CELL_HOOK_MM
    doc = json.loads(calibration_path(session).read_text())
    assert doc["settings"]["hook_mm"] == list(CELL_HOOK_MM)
    assert "hook 25, 0, 45 mm (the session's cell)" in summary
