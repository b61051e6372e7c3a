"""The compensation screen refuses a calibration beyond its prior (issue 31): the status
names the parameters and what to do, no preview, nothing to write."""

from __future__ import annotations

import asyncio
import dataclasses
import json

import numpy as np
import pytest

from station.model.digest import with_digest
from tests.compensation import truth_calibration
from tests.system.tui.screen_text import screen_lines
from tests.system.tui.snapshot_apps import TARGETS, base_app, settle

pytestmark = pytest.mark.system


def test_the_compensation_screen_refuses_an_implausible_calibration(tmp_path, monkeypatch):
    from station.tui.screens.compensate import CompensationScreen

    app = base_app(tmp_path, monkeypatch, CompensationScreen)
    cal = truth_calibration(0)
    values = cal.values.copy()
    values[cal.names.index("a2")] += 20.0  # mm, 40 tolerances
    prior = np.full(values.shape, 1e6)
    prior[:24] = 0.5
    doc = dataclasses.replace(cal, values=values, prior_sigma=prior).to_json()
    doc["robot_serial"] = "virtual-0"
    (tmp_path / app.state.calibration_path).write_text(json.dumps(with_digest(doc)),
                                                       encoding="utf-8")
    (tmp_path / "targets.csv").write_text(TARGETS, encoding="utf-8")

    async def run() -> None:
        async with app.run_test(size=(120, 40)) as pilot:
            await pilot.pause()
            screen = pilot.app.screen
            screen.query_one("#targets-path").value = "targets.csv"
            screen.action_preview()
            await settle(pilot)
            shown = " ".join(line.strip() for line in screen_lines(app))
            assert screen.preview is None and not screen.check_action("write", ())
            assert "refused: 1 parameter(s) beyond 5 prior sigmas" in shown, shown
            assert "a2 +" in shown and "(limit 2.5 mm)" in shown, shown
            assert "Next: recalibrate (r: Identify)" in shown, shown

    asyncio.run(run())
