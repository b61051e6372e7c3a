"""The TUI's validation screen on the virtual cell: offered after identification, it runs
`station validate` on the devices the setup connected and shows the before/after table."""

from __future__ import annotations

import asyncio
import json

import pytest
from textual.widgets import DataTable, Input

from station.model.calibration import read_calibration
from station.model.envelope import Envelope
from station.session import read_session
from station.tui.screens.validate import ValidationScreen
from tests.compensation import write_truth_calibration
from tests.system.tui.test_tui_support import devices_ready, press, sim_app, wait_for
from tests.system.validate.test_validate_cli import _envelope

pytestmark = pytest.mark.system


def test_validation_screen_runs_and_shows_the_table(tmp_path):
    asyncio.run(_validation_screen(tmp_path))


async def _validation_screen(tmp_path):
    app = sim_app(tmp_path, poses=20)
    envelope: Envelope = _envelope()
    cal_path = write_truth_calibration(tmp_path / "S.calibration.json", seed=0,
                                       envelope=envelope)
    async with app.run_test(size=(100, 30)) as pilot:
        await devices_ready(pilot, app)
        app.state.session_path = tmp_path / "S.h5"
        app.state.calibration_path = cal_path
        app.state.calibration = read_calibration(cal_path)
        app.open_validation()
        await wait_for(pilot, lambda: isinstance(app.screen, ValidationScreen)
                       and bool(app.screen.query("#val-n")), 5, "the screen")
        app.screen.query_one("#val-n", Input).value = "3"
        await press(pilot, "f5")
        await wait_for(pilot, lambda: app.screen.doc is not None or any(
            "validation failed" in message for _, _, message in app.notified),
                       90, "the validation run")
        doc = app.screen.doc
        assert doc is not None, app.notified
        assert app.screen.query_one("#val-table", DataTable).row_count == 2
    saved = json.loads((tmp_path / "S.validation.json").read_text())
    assert saved["compensated"]["rmse_mm"] == doc["compensated"]["rmse_mm"]
    assert saved["compensated"]["rmse_mm"] < 0.02 < 0.3 < saved["uncompensated"]["rmse_mm"]
    assert saved["truth_3d_mm"]["compensated"]["rmse_mm"] < 1e-4
    session = read_session(tmp_path / "S.validation.h5")
    assert session.complete and session.n_poses == 2 * (3 + 15)
    assert session.config["purpose"] == "validation"
