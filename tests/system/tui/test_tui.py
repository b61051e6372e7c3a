"""The operator TUI driven by a Pilot on the virtual cell: the whole flow, a pulled
indicator cable, attended review with skip and retake, abort and resume, and a cell
whose devices are missing. Assertions are on the files the station writes."""

from __future__ import annotations

import asyncio
import json

import numpy as np
import pytest
from textual.widgets import Input

from station.session import PoseFlag, read_session
from station.tui.screens.collect import CollectScreen
from station.tui.screens.identify import IdentifyScreen
from station.tui.screens.setup import SetupScreen
from station.tui.screens.validate import ValidationScreen
from tests.system.tui.test_tui_support import (
    collect_finished,
    devices_ready,
    notifications,
    press,
    sim_app,
    wait_for,
)

pytestmark = pytest.mark.system


def assert_every_plan_pose_once(session, n: int) -> None:
    index = np.asarray(session.poses.plan_index, int)
    assert sorted(index.tolist()) == list(range(n)), "each plan pose stored exactly once"


# A whole plan, smaller than the station's 120 poses to keep the suite within its budget
# (the 120-pose procedure is test_run_sim's); above the 31 parameters with room for 10 folds
WHOLE_FLOW_POSES = 40


def test_whole_flow_setup_to_certificate(tmp_path):
    asyncio.run(_whole_flow_setup_to_certificate(tmp_path))


async def _whole_flow_setup_to_certificate(tmp_path):
    """Setup, a whole plan, identification, validation, certificate: the files say it all."""
    app = sim_app(tmp_path, poses=WHOLE_FLOW_POSES)
    async with app.run_test(size=(80, 24)) as pilot:
        await devices_ready(pilot, app)
        assert isinstance(app.screen, SetupScreen)
        # the identity fields come pre-filled from sim.toml's [identity]; the operator edits one
        form = {f: app.screen.value(f) for f in ("operator", "robot_serial", "sensor_model",
                                                  "sensor_serial", "indicator_serial")}
        assert form == {"operator": "Test Operator", "robot_serial": "virtual-0",
                        "sensor_model": "virtual drawstring sensor",
                        "sensor_serial": "virtual-0", "indicator_serial": "virtual-0"}
        app.screen.query_one("#sensor_serial", Input).value = "DS-edited"
        await press(pilot, "f5")
        await wait_for(pilot, lambda: isinstance(app.screen, CollectScreen), 30, "collection")
        await wait_for(pilot, lambda: collect_finished(app), 150, "the plan collected")
        screen = app.screen
        assert screen.dialogue.closed and not screen.dialogue.stopped
        await press(pilot, "i")
        await wait_for(pilot, lambda: isinstance(app.screen, IdentifyScreen), 5, "identification")
        await wait_for(pilot, lambda: app.screen.n_poses == WHOLE_FLOW_POSES, 10,
                       "the session read")
        await press(pilot, "r")
        await wait_for(pilot, lambda: app.state.calibration is not None and
                       not app.screen.running, 60, "the calibration")
        # a validation run of this calibration (3 fresh poses) goes into its certificate
        await press(pilot, "v")
        await wait_for(pilot, lambda: isinstance(app.screen, ValidationScreen)
                       and bool(app.screen.query("#val-n")), 5, "the validation screen")
        app.screen.query_one("#val-n", Input).value = "3"
        await press(pilot, "f5")
        await wait_for(pilot, lambda: app.screen.doc is not None or any(
            "validation failed" in text for text in notifications(app)), 90, "the validation")
        assert app.screen.doc is not None, notifications(app)
        await press(pilot, "escape")
        await wait_for(pilot, lambda: isinstance(app.screen, IdentifyScreen), 5, "back")
        await press(pilot, "c")
        await pilot.pause(0.05)
        await press(pilot, "w")
        await wait_for(pilot, lambda: app.state.certificate is not None, 90, "the certificate")
        session_path = app.state.session_path
        cal_path = app.state.calibration_path
        issued = app.state.certificate

    session = read_session(session_path)
    assert session.complete and session.n_poses == WHOLE_FLOW_POSES
    assert_every_plan_pose_once(session, WHOLE_FLOW_POSES)
    assert session.identity["operator"] == "Test Operator"
    assert session.identity["robot"]["serial"] == "virtual-0"
    assert session.identity["robot"]["controller"] == "virtual IRC5"
    sensor = session.identity["sensor"]
    assert (sensor["model"], sensor["serial"]) == ("virtual drawstring sensor", "DS-edited")
    assert sensor["calibration_ref"] == "virtual calibration VC-0"  # from sim.toml
    assert session.identity["indicator"]["serial"] == "virtual-0"
    assert session.identity["indicator"]["model"] == "virtual indicator"
    assert np.all(session.poses.n_samples >= 10)
    assert np.all(np.isfinite(session.poses.cartesian_mm))
    # The joints stored are where the robot stood, within the procedure's target tolerance.
    targets = session.plan_joints_deg[np.asarray(session.poses.plan_index, int)]
    assert np.max(np.abs(session.poses.joints_deg - targets)) < 0.05

    cal = json.loads(cal_path.read_text())
    assert cal["n_poses"] == WHOLE_FLOW_POSES and cal["model"] == "cartesian"
    before, after, cv = (cal["metrics"][k]["rmse_mm"] for k in ("before", "after", "cv"))
    assert after < before / 10, (before, after)  # the virtual robot's errors were found
    assert cv < 0.1
    assert issued.pdf_path.is_file() and issued.json_path.is_file()
    cert = json.loads(issued.json_path.read_text())
    # the certificate went through the pipeline's certify step: the validation screen's run
    # of this calibration is its validation section, and it is recorded in the registry
    validation = json.loads(session_path.with_name(session_path.stem + ".validation.json")
                            .read_text())
    assert cert["validation"]["n_poses"] == 3
    assert cert["validation"]["calibration_digest"] == cal["digest"]
    assert cert["validation"]["compensated"]["rmse_mm"] == validation["compensated"]["rmse_mm"]
    assert cert["acceptance"]["failed"] == [] and cert["acceptance"]["incomplete"] == [], \
        cert["acceptance"]
    assert cert["acceptance"]["verdict"] == "PASS"
    from station.registry import Registry, resolve

    with Registry.open(resolve(None)) as registry:
        assert registry.entry(issued.registry_id)["certificate_id"] == issued.certificate_id
    # issue 24: the TUI's calibration is the CLI's, digest for digest (identify twice from
    # the command line, once from the TUI), and the certificate names that digest
    from station.cli import main

    for name in ("cli-1.json", "cli-2.json"):
        assert main(["identify", str(session_path), "--out", str(tmp_path / name)]) == 0
        assert json.loads((tmp_path / name).read_text())["digest"] == cal["digest"]
    assert cert["calibration"]["digest"] == cal["digest"]


def test_indicator_pulled_mid_collection(tmp_path):
    asyncio.run(_indicator_pulled_mid_collection(tmp_path))


async def _indicator_pulled_mid_collection(tmp_path):
    """Pause holds the run; unplugging the indicator notifies, the pose waits, replugging
    resumes; no pose is lost or duplicated."""
    app = sim_app(tmp_path, poses=32)
    async with app.run_test(size=(80, 24)) as pilot:
        await devices_ready(pilot, app)
        await press(pilot, "f5")
        await wait_for(pilot, lambda: app.run_ is not None and app.run_.writer.n_poses >= 8, 60,
                       "eight poses stored")
        # pause holds before the next pose; p again goes on
        await press(pilot, "p")
        await wait_for(pilot, lambda: app.collect_screen.phase == "paused", 20, "the pause")
        held = app.run_.writer.n_poses
        await pilot.pause(0.5)
        assert app.run_.writer.n_poses == held
        await press(pilot, "p")
        await wait_for(pilot, lambda: app.run_.writer.n_poses > held, 20, "the run going on")
        indicator = app.state.cell.indicator
        indicator.unplug()
        await wait_for(pilot, lambda: any("Device not answering" in n
                                          for n in notifications(app)), 20, "the outage notice")
        stored = app.run_.writer.n_poses
        await pilot.pause(1.0)
        assert app.run_.writer.n_poses <= stored + 1  # nothing goes on without the indicator
        assert app.collect_screen.cable.outage.startswith("indicator:")  # the screen shows it
        indicator.replug()
        await wait_for(pilot, lambda: any("Device back" in n for n in notifications(app)), 20,
                       "the device-back notice")
        await wait_for(pilot, lambda: collect_finished(app), 90, "the rest of the plan")
        path = app.state.session_path

    session = read_session(path)
    assert session.complete and session.n_poses == 32
    assert_every_plan_pose_once(session, 32)
    kinds = [e.kind for e in session.events]
    assert "skipped" not in kinds
    outage = [e.message for e in session.events if e.message.startswith("outage: indicator")]
    assert outage, "the outage is in the session's event log"
    assert any("answers again" in e.message for e in session.events)
    # Raw samples of every pose are clean and at rest (no sample from the outage itself).
    assert np.all(session.poses.length_spread_mm < 0.05)


def test_attended_review_skip_abort_then_resume(tmp_path):
    asyncio.run(_attended_review_skip_abort_then_resume(tmp_path))


async def _attended_review_skip_abort_then_resume(tmp_path):
    """Attended: accept, retake, skip with a reason; abort; resume from the recent list
    unattended; the session ends complete but for the skipped pose, finished by the
    operator."""
    app = sim_app(tmp_path, poses=32)
    async with app.run_test(size=(80, 24)) as pilot:
        await devices_ready(pilot, app)
        await press(pilot, "f4")  # attended
        await press(pilot, "f5")
        await wait_for(pilot, lambda: isinstance(app.screen, CollectScreen), 30, "collection")
        screen = app.screen

        async def at(what: str) -> None:
            await wait_for(pilot, lambda: screen.dialogue.wait == what
                           and not screen.dialogue.answered, 30,
                           f"the procedure to wait for {what}")

        # pose 1: let the station move the robot, accept
        await at("move")
        await press(pilot, "g")
        await at("review")
        await press(pilot, "a")
        # pose 2: retake once, then accept
        await at("move")
        await press(pilot, "g")
        await at("review")
        await press(pilot, "r")
        await wait_for(pilot, lambda: screen.progress.rejected == 1, 30,
                       "the retake (the key handled before the next review is awaited)")
        await at("review")
        await press(pilot, "a")
        # pose 3: skip with a typed reason
        await at("move")
        await press(pilot, "s")
        await pilot.pause(0.05)
        await press(pilot, "end", "enter")  # "other (type below)"
        await press(pilot, *"cable", "space", *"rubs")
        await press(pilot, "enter")
        # pose 4: abort while the procedure waits for the move
        await at("move")
        await press(pilot, "x")
        await pilot.pause(0.05)
        await press(pilot, "y")
        await wait_for(pilot, lambda: collect_finished(app) and screen.dialogue.closed, 20,
                       "the abort")
        path = app.state.session_path
        partial = read_session(path)
        assert not partial.complete and partial.n_poses == 2

        # resume: back to setup, unattended, pick the session from the recent list
        # awaited: a key pressed while the screens are changing went to the one leaving
        await app.pop_screen()
        await pilot.pause(0.05)
        await press(pilot, "f4")  # unattended again
        await press(pilot, "f3")
        await wait_for(pilot, lambda: bool(getattr(app.screen, "infos", None)), 10,
                       "the recent sessions")
        await press(pilot, "enter")
        await wait_for(pilot, lambda: type(app.screen).__name__ == "ResumeConfirmScreen", 30,
                       "the resume question")  # nothing moves before the operator says yes
        await press(pilot, "y")
        await wait_for(pilot, lambda: isinstance(app.screen, CollectScreen) and
                       app.screen is not screen, 30, "the resumed collection")
        await wait_for(pilot, lambda: collect_finished(app), 90, "the resumed collection")
        resumed = app.screen
        assert resumed.dialogue.closed  # every missing pose, the skipped one too, was stored
        final = app.state.session_path

    session = read_session(final)
    assert final == path and session.complete and session.n_poses == 32
    assert_every_plan_pose_once(session, 32)
    messages = [(e.kind, e.message) for e in session.events]
    assert any(k == "skipped" and "cable rubs" in m for k, m in messages)
    assert any(k == "rejected" and "retake" in m for k, m in messages)
    assert any(k == "resume" for k, _ in messages)
    flags = np.asarray(session.poses.flags, int)
    assert int(np.sum(flags & PoseFlag.RESUMED != 0)) == 1
    assert flags[1] & PoseFlag.RETRIED  # the retaken pose


def test_quit_mid_collection_keeps_every_stored_pose(tmp_path):
    asyncio.run(_quit_mid_collection_keeps_every_stored_pose(tmp_path))


async def _quit_mid_collection_keeps_every_stored_pose(tmp_path):
    """Ctrl+Q asks first; yes finishes the current pose, closes the session resumable."""
    app = sim_app(tmp_path, poses=32)
    async with app.run_test(size=(80, 24)) as pilot:
        await devices_ready(pilot, app)
        await press(pilot, "f5")
        await wait_for(pilot, lambda: app.run_ is not None and app.run_.writer.n_poses >= 3, 60,
                       "three poses stored")
        await press(pilot, "ctrl+q")
        await wait_for(pilot, lambda: type(app.screen).__name__ == "ConfirmScreen", 5,
                       "the question")
        await press(pilot, "y")
        path = app.state.session_path
    session = read_session(path)
    assert not session.complete and 3 <= session.n_poses < 32
    index = np.asarray(session.poses.plan_index, int).tolist()
    assert index == list(range(len(index)))  # in plan order, none twice, none lost


def test_missing_devices_say_what_to_check(tmp_path):
    asyncio.run(_missing_devices_say_what_to_check(tmp_path))


async def _missing_devices_say_what_to_check(tmp_path):
    """A cell whose indicator port does not exist and whose controller refuses: each
    device says what to check, and collection cannot start."""
    from tests.system.tui.test_tui_snapshots import broken_cell_app

    app = broken_cell_app(tmp_path)
    async with app.run_test(size=(80, 24)) as pilot:
        await wait_for(pilot, lambda: app.bench is not None and not app.screen.busy, 30,
                       "the device tests")
        status = app.bench.status
        assert not status["indicator"].ok and "USB-RS485 adapter" in status["indicator"].hint
        assert not status["rws"].ok and "Ethernet cable" in status["rws"].hint
        await press(pilot, "f5")
        await pilot.pause(0.05)
        assert isinstance(app.screen, SetupScreen)
        assert any("not ready: see Devices" in n for n in notifications(app))
        assert not list((tmp_path / "sessions").glob("*.h5"))


def test_rapid_stopped_blocks_unattended_only(tmp_path):
    asyncio.run(_rapid_stopped_blocks_unattended_only(tmp_path))


async def _rapid_stopped_blocks_unattended_only(tmp_path):
    """RAPID stopped on the controller: the station cannot move the robot, so an
    unattended session cannot start; attended (the operator moves it) can."""
    app = sim_app(tmp_path, poses=32)
    async with app.run_test(size=(80, 24)) as pilot:
        await devices_ready(pilot, app)
        app.state.cell.controller.set_rapid_running(False)
        before = app.bench
        await press(pilot, "f2")
        # a new bench: the live readout can mark the old one's controller first, before the
        # device test has even started (and that test then clears app.bench while it runs)
        await wait_for(pilot, lambda: not app.screen.busy and app.bench is not None
                       and app.bench is not before and not app.bench.status["rws"].can_move,
                       20, "the controller re-tested")
        rws = app.bench.status["rws"]
        assert rws.ok and "PP to main" in rws.hint
        await press(pilot, "f5")
        assert isinstance(app.screen, SetupScreen) and app.run_ is None
        await press(pilot, "f4")
        assert app.bench.ready(attended=True)
        await press(pilot, "f5")
        await wait_for(pilot, lambda: isinstance(app.screen, CollectScreen), 30, "collection")
        await wait_for(pilot, lambda: app.screen.dialogue.wait == "move", 30, "the first pose")
