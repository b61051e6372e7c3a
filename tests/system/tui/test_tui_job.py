"""The operator's whole job in the TUI, driven key by key by a Pilot on the virtual cell
(issue 25): setup, collection, identification, validation, the certificate (PASS, every
rule shown), compensation of the validation poses (the files checked against `station
compensate` for the same calibration and targets, the module loaded through RWS in
manual mode), the history with the new certificate current, a drift check (ok) and, on a
virtual cell whose links drift by 0.3 mm, a drift check that says recalibrate.

Few poses and the virtual cell 100 times faster than life keep it within the suite's
budget; assertions are on the files the station writes and on the registry.
"""

from __future__ import annotations

import asyncio
import csv
import json
from pathlib import Path

import pytest

from station.registry import Registry, resolve
from station.tui.screens.certificate import CertificateScreen
from station.tui.screens.collect import CollectScreen
from station.tui.screens.compensate import CompensationScreen
from station.tui.screens.history import HistoryScreen
from station.tui.screens.identify import IdentifyScreen
from station.tui.screens.setup import SetupScreen
from station.tui.screens.validate import ValidationScreen
from tests.cli import station
from tests.system.tui.screen_text import clipped_widgets, cut_at_the_edge, screen_lines
from tests.system.tui.test_tui_support import (
    collect_finished,
    devices_ready,
    notifications,
    press,
    sim_app,
    wait_for,
)

pytestmark = pytest.mark.system
POSES = 40  # above the 31 parameters, with room for 10-fold cross-validation


def footer_keys(app) -> set[str]:
    return {b.key for _, b, enabled, _ in app.screen.active_bindings.values()
            if enabled and b.show}


def readable(app) -> None:
    """Nothing on the screen is cut by its edge (issue 25, at 80x24)."""
    lines = screen_lines(app)
    assert cut_at_the_edge(lines) == [] and clipped_widgets(app) == [], "\n".join(lines)


def test_the_whole_job_then_drift(tmp_path, monkeypatch):
    monkeypatch.setenv("STATION_REGISTRY", str(tmp_path / "registry.sqlite"))
    asyncio.run(_whole_job(tmp_path))
    asyncio.run(_drifted_robot(tmp_path))


async def _whole_job(tmp_path):
    app = sim_app(tmp_path, poses=POSES)
    async with app.run_test(size=(80, 24)) as pilot:
        # setup: every device answers; F5 makes the plan (its stages shown) and collects
        await devices_ready(pilot, app)
        assert isinstance(app.screen, SetupScreen) and {"f5", "f6"} <= footer_keys(app)
        await press(pilot, "f5")
        await wait_for(pilot, lambda: isinstance(app.screen, CollectScreen), 60, "collection")
        await wait_for(pilot, lambda: collect_finished(app), 120, f"{POSES} poses collected")
        readable(app)
        # identification, the job's hub: its steps' keys in the footer at 80x24
        await press(pilot, "i")
        await wait_for(pilot, lambda: isinstance(app.screen, IdentifyScreen)
                       and app.screen.n_poses == POSES, 10, "identification")
        assert {"v", "c", "k"} <= footer_keys(app)
        await press(pilot, "v")  # not possible yet: it says why, nothing opens
        await pilot.pause(0.1)
        assert isinstance(app.screen, IdentifyScreen)
        assert "validation needs a calibration" in notifications(app)[-1]
        await press(pilot, "r")
        await wait_for(pilot, lambda: app.state.calibration is not None
                       and not app.screen.running, 60, "the calibration")
        readable(app)
        # validation on 3 fresh poses
        await press(pilot, "v")
        await wait_for(pilot, lambda: isinstance(app.screen, ValidationScreen)
                       and bool(app.screen.query("#val-n")), 5, "the validation screen")
        await press(pilot, "n", "backspace", "backspace", "3", "enter")
        await wait_for(pilot, lambda: app.state.validation is not None or any(
            "validation failed" in n for n in notifications(app)), 120, "the validation")
        assert app.state.validation is not None, notifications(app)
        readable(app)
        # the certificate: PASS, every rule held and shown
        await press(pilot, "c")
        await wait_for(pilot, lambda: isinstance(app.screen, CertificateScreen), 5, "cert")
        await press(pilot, "w")
        await wait_for(pilot, lambda: app.state.certificate is not None or any(
            "not written" in n for n in notifications(app)), 120, "the certificate")
        issued = app.state.certificate
        assert issued is not None and issued.verdict == "PASS", notifications(app)
        await pilot.pause(0.1)
        shown = "\n".join(screen_lines(app))
        for rule in ("identity", "parameters", "cv_rmse", "validation"):
            assert f"held     {rule}:" in shown, shown
        assert "certificate.pdf (o opens it)" in shown
        readable(app)
        # compensation of the validation poses, written, then loaded in manual mode
        await press(pilot, "k")
        await wait_for(pilot, lambda: isinstance(app.screen, CompensationScreen)
                       and app.screen.preview is not None, 30, "the preview")
        screen = app.screen
        assert [r.name for r in screen.rows] == ["val_1", "val_2", "val_3"]
        assert all(r.compensated and r.in_envelope for r in screen.rows)
        await press(pilot, "w")
        await wait_for(pilot, lambda: screen.written is not None, 30, "the files")
        readable(app)
        controller = app.state.cell.controller
        controller.set_operation_mode("AUTO")
        await press(pilot, "l")  # refused in AUTO: nothing is asked, nothing sent
        await wait_for(pilot, lambda: "switch it to manual" in notifications(app)[-1], 10,
                       "the refusal")
        controller.set_operation_mode("MANR")
        controller.set_rapid_running(False)
        await press(pilot, "l")
        await wait_for(pilot, lambda: type(app.screen).__name__ == "ConfirmScreen", 10,
                       "the question")
        await press(pilot, "y")
        await wait_for(pilot, lambda: "Compensated" in controller.modules("T_ROB1"), 10,
                       "the module loaded")
        module_sent = controller.files["$HOME/Compensated.mod"]
        controller.set_operation_mode("AUTO")
        controller.set_rapid_running(True)
        written = screen.written
        targets = Path(screen.preview.targets_source)
        cal_path = app.state.calibration_path
        # the history: the new certificate current; a drift check says ok
        # awaited: a key pressed while the screens are changing went to the one leaving
        await app.pop_screen()
        await pilot.pause(0.05)
        await press(pilot, "c")
        await wait_for(pilot, lambda: isinstance(app.screen, CertificateScreen), 5, "cert")
        await press(pilot, "h")
        await wait_for(pilot, lambda: isinstance(app.screen, HistoryScreen)
                       and app.screen.history is not None, 10, "the history")
        history = app.screen.history
        assert history.current["certificate_id"] == issued.certificate_id
        assert history.entries[0]["certificate_id"] == issued.certificate_id  # newest first
        row = next(line for line in screen_lines(app) if issued.certificate_id in line
                   and "PASS" in line)  # its row in the table
        assert row.lstrip().startswith("●"), row  # the current one marked
        await press(pilot, "d")
        await wait_for(pilot, lambda: app.screen.result is not None or any(
            "drift check failed" in n for n in notifications(app)), 60, "the drift check")
        assert app.screen.result["verdict"] == "ok", notifications(app)
        assert "OK" in "\n".join(screen_lines(app))
        readable(app)

    # the files are those `station compensate` writes for the same calibration and targets
    assert (written / "Compensated.mod").read_bytes() == module_sent
    cli = tmp_path / "cli-compensation"
    result = station("compensate", cal_path, targets, "--out", cli, "--tool", "hook",
                     "--robot-serial", "virtual-0")  # the TUI checks the cell's robot too
    assert result.returncode == 0, result.stderr
    assert (written / "compensated.csv").read_text() == (cli / "compensated.csv").read_text()

    def undated(path):
        return [line for line in path.read_text().splitlines() if "UTC" not in line]

    assert undated(written / "Compensated.mod") == undated(cli / "Compensated.mod")
    mine, theirs = (json.loads((d / "compensation.json").read_text()) for d in (written, cli))
    for doc in (mine, theirs):
        doc.pop("written_at")
    assert mine == theirs
    rows = list(csv.DictReader((written / "compensated.csv").open()))
    assert [r["name"] for r in rows] == ["val_1", "val_2", "val_3"]
    with Registry.open(resolve(None)) as registry:
        current = registry.current("virtual-0")
        assert current["certificate_id"] == issued.certificate_id
        checks = registry.entries("virtual-0", kind="check")
        assert [c["verdict"] for c in checks] == ["ok"]


async def _drifted_robot(tmp_path):
    """The same robot with its links drifted by 0.3 mm (over the check's 10 poses, as
    `station check --sim --drift 0.3`): the drift check says recalibrate."""
    app = sim_app(tmp_path, poses=POSES, faults="drift=0.3", sim_poses=10)
    async with app.run_test(size=(80, 24)) as pilot:
        await devices_ready(pilot, app)
        await press(pilot, "f6")
        await wait_for(pilot, lambda: isinstance(app.screen, HistoryScreen)
                       and app.screen.history is not None, 10, "the history")
        await press(pilot, "d")
        await wait_for(pilot, lambda: app.screen.result is not None or any(
            "drift check failed" in n for n in notifications(app)), 60, "the drift check")
        doc = app.screen.result
        assert doc is not None and doc["verdict"] == "recalibrate", notifications(app)
        shown = "\n".join(screen_lines(app))
        assert "RECALIBRATE" in shown and "collect a new session" in shown
        readable(app)
    with Registry.open(resolve(None)) as registry:
        verdicts = [c["verdict"] for c in registry.entries("virtual-0", kind="check")]
    assert verdicts == ["ok", "recalibrate"]
