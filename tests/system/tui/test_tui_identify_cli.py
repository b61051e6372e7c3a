"""The CLI and the TUI identify a session into the same CAL.json: both fill in one
`station.run.identify.IdentifyRequest` and run one step, so nothing but the run time (and
the digest that covers it) may differ."""

from __future__ import annotations

import asyncio
import json
import shutil

import pytest
from textual.widgets import Select

from station.cli import build_parser
from station.commands.identify import request_from_args
from station.config.cell import load_config
from station.run.identify import IdentifyRequest
from station.tui.app import StationApp
from station.tui.screens.identify import IdentifyScreen, calibration_path
from station.tui.state import TuiOptions
from tests.cli import ROOT, station
from tests.system.tui.test_tui_support import press, wait_for

pytestmark = pytest.mark.system

RECORDING = ROOT / "recordings" / "sim_irb120_seed0.h5"
TIMING = ("elapsed_s", "digest")  # the fit's run time, and the digest over the whole file
SETTINGS = IdentifyRequest(method="ukf-slm", model="cartesian")  # the TUI's defaults


def _without_timing(doc: dict) -> dict:
    return {key: value for key, value in doc.items() if key not in TIMING}


def test_the_cli_and_the_tui_write_the_same_calibration(tmp_path):
    session = tmp_path / "S.h5"
    shutil.copyfile(RECORDING, session)
    cli_args = ["identify", str(session), "--method", SETTINGS.method, "--model",
                SETTINGS.model, "--out", str(tmp_path / "A.json")]
    assert request_from_args(build_parser().parse_args(cli_args)) == SETTINGS
    result = station(*cli_args)
    assert result.returncode == 0, result.stderr

    tui_request = asyncio.run(_identify_in_the_tui(tmp_path, session))
    assert tui_request == SETTINGS

    cli_doc = json.loads((tmp_path / "A.json").read_text())
    tui_doc = json.loads(calibration_path(session).read_text())
    assert set(cli_doc) == set(tui_doc)
    assert cli_doc["elapsed_s"] > 0 and tui_doc["elapsed_s"] > 0
    assert _without_timing(cli_doc) == _without_timing(tui_doc)
    assert (cli_doc["model"], cli_doc["n_poses"]) == ("cartesian", 120)


def test_every_identify_option_reaches_the_step_the_tui_calls(tmp_path):
    """The options the TUI has no selector for go through the same request into the same
    call (`identify_session`, what the screen's worker runs)."""
    from station.run.identify import identify_session

    options = ["--method", "slm", "--model", "joints", "--cv", "5", "--seed", "3", "--prior",
               "none", "--loss", "linear", "--keep-outliers", "--length-sigma", "0.03",
               "--hook", "25,0,45", "--robot", "irb120"]
    cli_args = ["identify", str(RECORDING), *options, "--out", str(tmp_path / "A.json")]
    request = request_from_args(build_parser().parse_args(cli_args))
    assert request == IdentifyRequest(method="slm", model="joints", cv_folds=5, seed=3,
                                      prior="none", loss="linear", exclude_outliers=False,
                                      length_sigma_mm=0.03, robot="irb120",
                                      hook_mm=(25.0, 0.0, 45.0))
    result = station(*cli_args)
    assert result.returncode == 0, result.stderr
    identify_session(RECORDING, request, out=tmp_path / "B.json")
    cli_doc = json.loads((tmp_path / "A.json").read_text())
    run_doc = json.loads((tmp_path / "B.json").read_text())
    assert _without_timing(cli_doc) == _without_timing(run_doc)
    assert (cli_doc["method"], cli_doc["model"], cli_doc["metrics"]["cv"] is not None) == (
        "slm", "joints", True)


async def _identify_in_the_tui(tmp_path, session) -> IdentifyRequest:
    options = TuiOptions(sessions_dir=tmp_path / "sessions", state_dir=tmp_path / "state",
                         frozen_clock=True)
    app = StationApp(load_config(None), options,
                     first_screen=lambda: IdentifyScreen(session_path=session))
    async with app.run_test(size=(100, 30)) as pilot:
        await wait_for(pilot, lambda: isinstance(app.screen, IdentifyScreen)
                       and app.screen.n_poses == 120, 10, "the session read")
        screen = app.screen
        screen.query_one("#method", Select).value = SETTINGS.method
        screen.query_one("#model", Select).value = SETTINGS.model
        request = screen.request()
        await press(pilot, "r")
        await wait_for(pilot, lambda: app.state.calibration is not None and not screen.running,
                       60, "the calibration")
    return request
