"""Snapshot tests of every screen (pytest-textual-snapshot, 80x24 unless said).

Deterministic by construction: fixed seeds and files, relative paths (the test runs in
tmp_path), the frozen-clock option (no creation times or durations on screen, a fixed
certificate issue time), and the collection screen fed a fixed sequence of the
procedure's own event objects instead of a live run. Update with
`pytest tests/system/tui/test_tui_snapshots.py --snapshot-update` after a deliberate change,
and look at the report before committing the new SVGs.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from station.collect.events import (
    Accepted,
    AwaitingReview,
    CollectEvent,
    PoseStarted,
    PoseTiming,
    Progress,
    Rejected,
    RunStarted,
    Sampled,
    Settling,
)
from station.collect.samples import PoseCheck
from station.config.cell import load_config
from station.model.held import Held, HoldCause
from station.session import PoseRecord, SessionWriter
from station.tui.app import StationApp
from station.tui.state import TuiOptions
from tests.conftest import RECORDINGS

pytestmark = pytest.mark.system

TARGET = np.array([12.5, -35.25, 20.0, 45.0, -60.5, 90.0])
ACTUAL = TARGET + np.array([0.004, -0.002, 0.0, 0.003, -0.001, 0.002])


def broken_cell_app(tmp_path: Path) -> StationApp:
    """A real-cell configuration whose indicator port does not exist and whose controller
    refuses connections (port 9 on loopback), joints over RWS."""
    toml = tmp_path / "broken-cell.toml"
    toml.write_text(
        '[cell]\nname = "bench cell"\nrobot = "irb120"\n'
        '[indicator]\nport = "/dev/ttyNOPE0"\nregister_map = "generic-float32"\n'
        'timeout_s = 0.05\nretries = 0\n'
        '[rws]\nurl = "http://127.0.0.1:9"\nrw = 6\ntimeout_s = 1.0\n'
        '[joints]\nsource = "rws"\n',
        encoding="utf-8",
    )
    options = TuiOptions(config_path=toml, sessions_dir=tmp_path / "sessions",
                         state_dir=tmp_path / "state", frozen_clock=True)
    app = StationApp(load_config(toml), options)
    app.state.operator = "A. Operator"
    return app


def record(plan_index: int, length_mm: float) -> PoseRecord:
    t = 1.8e9 + plan_index
    return PoseRecord(plan_index, t, t + 0.4, ACTUAL, np.full(6, 0.001), None, None, length_mm,
                      0.012, 20, 0, np.linspace(t, t + 0.4, 20), np.full(20, length_mm))


def collection_events(attended: bool) -> list[CollectEvent]:
    """What the procedure emits up to pose 37 of 120 (fixed times and figures)."""
    t = 1.8e9
    mode = "attended" if attended else "unattended"
    ev = [CollectEvent(t, RunStarted(120, attended), "120 poses, " + mode, n=120)]
    for k, length in ((34, 512.3456), (35, 498.0021), (36, 601.7788)):
        ev.append(CollectEvent(t, Accepted(record(k - 1, length), PoseTiming()),
                               plan_index=k - 1, k=k, n=120))
    ev.append(CollectEvent(t, Rejected(("length spread 0.0712 mm > 0.05 mm",)), plan_index=35,
                           k=36, n=120, attempt=1))
    ev.append(CollectEvent(t, Progress(36, 120, 35, 1, 2, 312.0, 745.0, 0.012), k=36, n=120))
    ev.append(CollectEvent(t, PoseStarted(TARGET), plan_index=36, k=37, n=120))
    if attended:
        check = PoseCheck((), ("length spread 0.0612 mm > 0.05 mm",), 433.2109, 0.0612, ACTUAL,
                          np.full(6, 0.001), 0.004, None, None)
        ev.append(CollectEvent(t, Sampled(check, 20, 0), plan_index=36, k=37, n=120, attempt=1))
        ev.append(CollectEvent(t, AwaitingReview(check), plan_index=36, k=37, n=120,
                               attempt=1))
    else:
        ev.append(CollectEvent(t, Settling(), plan_index=36, k=37, n=120, attempt=1))
    return ev


def collect_app(attended: bool) -> StationApp:
    from station.tui.screens.collect import CollectScreen

    options = TuiOptions(sim=True, frozen_clock=True)
    return StationApp(load_config(None), options,
                      first_screen=lambda: CollectScreen(start=False, attended=attended))


async def feed_collection(pilot, attended: bool) -> None:
    screen = pilot.app.screen
    for event in collection_events(attended):
        screen.handle_event(event)
    screen.show_actual(ACTUAL)
    screen.cable.length_mm = 433.2109
    screen.cable.std_mm = 0.0087
    await pilot.pause()


@pytest.fixture(scope="module")
def robotcali_calibration():
    """A calibration with fixed figures (not the engine's, so that a change of the
    estimators does not change these snapshots): 120 poses, two parameters held, an
    outlier and a block of four, a drift found from reference visits."""
    from station.model.calibration import Calibration
    from station.model.calibration_report import CalibrationReport
    from station.model.parameters import ANCHOR, CABLE_ZERO, N_PARAMETERS

    rng = np.random.default_rng(7)
    identified = np.ones(N_PARAMETERS, bool)
    held = {1: Held(HoldCause.NO_EFFECT), 3: Held(HoldCause.COMBINATION, ("anchor_x", "anchor_y"))}
    identified[list(held)] = False
    values = np.round(rng.normal(0.0, 0.2, N_PARAMETERS), 4)
    values[~identified] = 0.0
    values[ANCHOR], values[CABLE_ZERO] = (401.2, -298.7, 0.8), -49.6
    sigma = np.where(identified, np.round(np.abs(rng.normal(0, 0.01, N_PARAMETERS)), 5), np.nan)
    base = np.zeros(N_PARAMETERS)
    base[ANCHOR], base[CABLE_ZERO] = (400.9, -299.1, 1.1), -50.2
    before = np.round(rng.normal(0.0, 0.55, 120), 4)
    after = np.round(rng.normal(0.0, 0.08, 120), 4)
    cv = np.round(after * 1.4, 4)

    def metrics(r):
        return {"rmse_mm": float(np.sqrt(np.mean(r**2))), "mean_abs_mm": float(np.mean(abs(r))),
                "max_mm": float(np.max(abs(r)))}

    return Calibration(
        method="ukf-slm", model="cartesian", robot="irb120", n_poses=120, values=values,
        base_values=base, sigma=sigma, identified=identified, held=held,
        metrics={"before": metrics(before), "after": metrics(after), "cv": metrics(cv)},
        residuals_before_mm=before, residuals_after_mm=after, cv_residuals_mm=cv,
        outliers=[17, 60, 61, 62, 63], condition_number=214.0, elapsed_s=2.0,
        report=CalibrationReport.from_json({"robust": {"loss": "tukey"}, "outlier_share": 5 / 120,
            "outlier_blocks": [[60, 63]],
            "warnings": ["1 block(s) of consecutive outliers (rows 60-63): the set-up "
                         "probably changed during the collection"],
            "drift": {"status": "found", "n_visits": 13, "message": (
                "13 reference-pose visits: cable-zero drift of 0.297 mm over the "
                "collection (first-order warm-up in time, time constant 385 s, noise "
                "0.0043 mm, p = 7.1e-12), removed")}}))


def identify_app(tmp_path: Path, monkeypatch, calibration) -> StationApp:
    from station.certificate.certify import DEFAULT_SETTINGS
    from station.tui.screens.identify import IdentifyScreen, calibration_path

    monkeypatch.chdir(tmp_path)
    session = Path("robotcali.h5")
    shutil.copy(RECORDINGS / "robotcali_120.h5", session)
    options = TuiOptions(frozen_clock=True, sessions_dir=Path("sessions"),
                         state_dir=Path("state"))
    app = StationApp(load_config(None), options, first_screen=IdentifyScreen)
    app.state.session_path = session
    app.state.calibration = calibration
    app.state.calibration_path = calibration_path(session)
    app.state.identify_settings = DEFAULT_SETTINGS
    return app


async def settle(pilot) -> None:
    await pilot.app.workers.wait_for_complete()
    await pilot.pause()
    await pilot.pause()


# -- the screens ------------------------------------------------------------------------------

def test_setup_devices_missing(snap_compare, tmp_path):
    app = broken_cell_app(tmp_path)

    async def connected(pilot):
        while app.bench is None or app.screen.busy:
            await pilot.pause(0.05)
        await pilot.pause()

    assert snap_compare(app, run_before=connected)


def test_collection_unattended(snap_compare):
    assert snap_compare(collect_app(False), run_before=lambda p: feed_collection(p, False))


def test_collection_attended_review(snap_compare):
    assert snap_compare(collect_app(True), run_before=lambda p: feed_collection(p, True))


def test_collection_skip_reason(snap_compare):
    async def ask(pilot):
        await feed_collection(pilot, True)
        await pilot.press("s")
        await pilot.pause()

    assert snap_compare(collect_app(True), run_before=ask)


def test_collection_wide(snap_compare):
    assert snap_compare(collect_app(False), run_before=lambda p: feed_collection(p, False),
                        terminal_size=(200, 50))


def test_identify_figures(snap_compare, tmp_path, monkeypatch, robotcali_calibration):
    app = identify_app(tmp_path, monkeypatch, robotcali_calibration)
    assert snap_compare(app, run_before=settle)


def test_identify_residuals(snap_compare, tmp_path, monkeypatch, robotcali_calibration):
    app = identify_app(tmp_path, monkeypatch, robotcali_calibration)
    assert snap_compare(app, press=["2"], run_before=settle)


def test_identify_parameters(snap_compare, tmp_path, monkeypatch, robotcali_calibration):
    app = identify_app(tmp_path, monkeypatch, robotcali_calibration)
    assert snap_compare(app, press=["3"], run_before=settle)


def test_certificate_written(snap_compare, tmp_path, monkeypatch, robotcali_calibration):
    """How a written certificate is shown (the writing itself: test_tui.py, tmux test)."""
    from station.certificate.certify import Issued
    from station.tui.screens.certificate import CertificateScreen, certificate_dir

    app = identify_app(tmp_path, monkeypatch, robotcali_calibration)
    app.first_screen = CertificateScreen
    out = certificate_dir(app.state.session_path)
    app.state.certificate = Issued(out / "certificate.json", out / "certificate.pdf", {
        "certificate_id": "SC-20260101-0123456789",
        "acceptance": {"threshold_mm": 0.3, "value_mm": 0.1134, "verdict": "PASS"},
    })
    assert snap_compare(app, run_before=settle)


def test_sessions(snap_compare, tmp_path, monkeypatch):
    from station.tui.screens.resume import ResumeScreen

    monkeypatch.chdir(tmp_path)
    sessions = Path("sessions")
    sessions.mkdir()
    shutil.copy(RECORDINGS / "robotcali_120.h5", sessions / "20260105-robotcali.h5")
    plan = np.tile(TARGET, (40, 1)) + np.arange(40)[:, None] * 0.5
    identity = {"operator": "A. Operator", "robot": {"model": "irb120", "serial": "120-0001"}}
    with SessionWriter.create(sessions / "20260107-cell-a.h5", identity, {}, plan) as writer:
        for i in range(12):
            writer.append_pose(dataclasses.replace(record(i, 400.0 + i), joints_deg=plan[i]))
    (sessions / "notes.txt").write_text("not a session\n")
    os.utime(sessions / "20260105-robotcali.h5", (1.8e9, 1.8e9))
    os.utime(sessions / "20260107-cell-a.h5", (1.8e9 + 100, 1.8e9 + 100))
    options = TuiOptions(frozen_clock=True, sessions_dir=sessions, state_dir=Path("state"))
    app = StationApp(load_config(None), options, first_screen=lambda: ResumeScreen(root=sessions))

    async def listed(pilot):
        from textual.widgets import DirectoryTree

        tree = app.screen.query_one(DirectoryTree)
        while not app.screen.infos or not tree.root.children:
            await pilot.pause(0.05)
        await pilot.pause()

    assert snap_compare(app, run_before=listed)
