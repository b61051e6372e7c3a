"""The TUI at 80x24 as the newcomer of issue 15 met it, one Pilot test per fix.

Footer keys apply in the state shown; the collection header stays on the pose worked
on; pose numbers are 1-based with the plan index named as such; no form field or table
status is cut at 80 columns; the parameter table takes Down and PgDn; F2 answers; a
second `w` asks before replacing a certificate; the file picker leaves the sessions
folder.
"""

from __future__ import annotations

import asyncio
import functools
import json
from pathlib import Path

import numpy as np
import pytest
from textual.widgets import DataTable, Input

from station.collect.events import AwaitingReview, CollectEvent, Paused, PoseStarted, Sampled
from station.collect.samples import PoseCheck
from tests.system.tui import test_tui_snapshots as snapshots
from tests.system.tui.test_tui_snapshots import (
    ACTUAL,
    TARGET,
    broken_cell_app,
    collect_app,
    collection_events,
    identify_app,
)

pytestmark = pytest.mark.system
SIZE = (80, 24)


@pytest.fixture(scope="module")
def calibration():
    """The snapshot tests' calibration with fixed figures."""
    return snapshots.robotcali_calibration.__wrapped__()


def sync(test):
    """Run an async Pilot test in its own event loop (as test_tui.py does)."""

    @functools.wraps(test)
    def run(*args, **kwargs):
        return asyncio.run(test(*args, **kwargs))

    return run


def footer_actions(screen) -> set[str]:
    """The actions whose keys the footer shows now."""
    return {binding.action for _, binding, enabled, _ in screen.active_bindings.values()
            if enabled and binding.show}


# -- collection -------------------------------------------------------------------------------

def off_target_review() -> list[CollectEvent]:
    events = collection_events(attended=True)[:-2]  # up to pose 37 started
    check = PoseCheck(("robot not at the target (q1 off by 106.000 deg, limit 2)",), (),
                      433.2, 0.01, ACTUAL, np.full(6, 0.001), 0.004, None, None)
    t = 1.8e9
    return events + [CollectEvent(t, Sampled(check, 20, 0), plan_index=36, k=37, n=120,
                                  attempt=1),
                     CollectEvent(t, AwaitingReview(check), plan_index=36, k=37, n=120,
                                  attempt=1)]


@sync
async def test_a_pose_that_cannot_be_accepted_offers_no_accept_key() -> None:
    app = collect_app(attended=True)
    async with app.run_test(size=SIZE) as pilot:
        screen = app.screen
        for event in off_target_review():
            screen.handle_event(event)
        await pilot.pause()
        shown = footer_actions(screen)
        assert "accept" not in shown and {"retake", "skip"} <= shown
        text = str(screen.query_one("#next-step").render())
        assert "cannot be accepted" in text and "not at the target" in text


@sync
async def test_paused_footer_says_continue_and_header_stays_on_the_pose() -> None:
    app = collect_app(attended=False)
    async with app.run_test(size=SIZE) as pilot:
        screen = app.screen
        events = collection_events(attended=False)
        for event in events:
            screen.handle_event(event)
        await pilot.pause()
        assert "pause" in footer_actions(screen) and "resume" not in footer_actions(screen)
        screen.handle_event(CollectEvent(1.8e9, Paused(), "paused before the next pose", k=38))
        await pilot.pause()
        shown = footer_actions(screen)
        assert "resume" in shown and "pause" not in shown
        title = str(screen.query_one("#pose-title").render())
        assert title.startswith("Pose 37 of 120 (plan index 36)"), title
        assert "paused before pose 38" in title
        labels = {b.description for _, b, enabled, _ in screen.active_bindings.values()
                  if enabled and b.show}
        assert "Continue" in labels and "Pause" not in labels
        screen.handle_event(CollectEvent(1.8e9, PoseStarted(TARGET), plan_index=37, k=38,
                                         n=120))
        await pilot.pause()
        assert str(screen.query_one("#pose-title").render()) == "Pose 38 of 120 (plan index 37)"


@sync
async def test_log_names_poses_1_based_by_the_plans_numbering() -> None:
    """The log says "stored pose 34" for plan index 33 (issue 25: the plan's numbering,
    1-based, everywhere; the plan index itself is named in the pose's title)."""
    app = collect_app(attended=False)
    async with app.run_test(size=SIZE) as pilot:
        for event in collection_events(attended=False):
            app.screen.handle_event(event)
        await pilot.pause()
        log = "\n".join(str(line.text) for line in app.screen.query_one("#log").lines)
        assert "stored pose 34: 512.3456 mm" in log
        assert "(plan 33)" not in log and "plan index" not in log
        title = str(app.screen.query_one("#pose-title").render())
        assert title.startswith("Pose 37 of 120 (plan index 36)")


# -- identification ---------------------------------------------------------------------------

@sync
async def test_parameter_table_takes_down_and_pagedown(tmp_path, monkeypatch,
                                                        calibration) -> None:
    app = identify_app(tmp_path, monkeypatch, calibration)
    async with app.run_test(size=SIZE) as pilot:
        await app.workers.wait_for_complete()
        await pilot.press("3")
        await pilot.pause()
        table = app.screen.query_one("#params", DataTable)
        assert app.focused is table and "page(1)" in footer_actions(app.screen)
        await pilot.press("down")
        assert table.cursor_row == 1
        await pilot.press("pagedown")
        await pilot.pause()
        assert table.cursor_row > 5
        await pilot.press("1")
        assert "page(1)" not in footer_actions(app.screen)


@sync
async def test_parameter_status_fits_and_the_whole_reason_is_shown(
        tmp_path, monkeypatch, calibration) -> None:
    from station.model.held import Held, HoldCause
    from station.tui.screens.identify import STATUS_WIDTH, parameter_rows, short_reason

    long = Held(HoldCause.COMBINATION, ("anchor_x", "anchor_y", "anchor_z", "cable_zero"))
    assert len(short_reason(long)) <= STATUS_WIDTH and short_reason(long).endswith("+3")
    recorded = Held(HoldCause.RECORDED, text=long.reason)  # read from a CAL.json
    assert len(short_reason(recorded)) <= STATUS_WIDTH
    assert all(len(row[-1]) <= STATUS_WIDTH for row in parameter_rows(calibration))
    app = identify_app(tmp_path, monkeypatch, calibration)
    async with app.run_test(size=SIZE) as pilot:
        await app.workers.wait_for_complete()
        await pilot.press("3", "down", "down", "down")  # theta1: held, ≈ anchor_x, anchor_y
        await pilot.pause()
        reason = str(app.screen.query_one("#param-reason").render())
        assert "theta1" in reason and "combination of anchor_x, anchor_y" in reason


# -- certificate ------------------------------------------------------------------------------

@sync
async def test_second_w_asks_before_replacing_the_certificate(
        tmp_path, monkeypatch, calibration) -> None:
    import station.certificate
    import station.certificate.certify as certify
    from station.tui.screens.certificate import CertificateScreen, certificate_dir
    from station.tui.screens.confirm import ConfirmScreen

    calls = []

    def fake_write(session, cal, out_dir, **kwargs):
        calls.append(kwargs.get("overwrite"))
        out_dir.mkdir(exist_ok=True)
        (out_dir / "certificate.json").write_text(json.dumps({"n": len(calls)}))
        return certify.Issued(out_dir / "certificate.json", out_dir / "certificate.pdf", {
            "certificate_id": f"SC-{len(calls)}",
            "acceptance": {"threshold_mm": 0.3, "value_mm": 0.1, "verdict": "PASS"}})

    # the screen certifies through station.run.certify.certify, which looks the writer
    # up in the station.certificate package
    monkeypatch.setattr(station.certificate, "write_certificate", fake_write)
    app = identify_app(tmp_path, monkeypatch, calibration)
    app.first_screen = CertificateScreen
    out = certificate_dir(app.state.session_path)
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("w")
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert calls == [False]  # the first write needs no question
        await pilot.press("w")
        await pilot.pause()
        assert isinstance(app.screen, ConfirmScreen)
        await pilot.press("n")
        await pilot.pause()
        assert calls == [False] and json.loads((out / "certificate.json").read_text()) == {"n": 1}
        await pilot.press("w")
        await pilot.pause()
        await pilot.press("y")
        await app.workers.wait_for_complete()
        await pilot.pause()
        assert calls == [False, True]


# -- sessions ---------------------------------------------------------------------------------

@sync
async def test_file_picker_goes_up_out_of_the_sessions_folder(tmp_path, monkeypatch) -> None:
    from station.config.cell import load_config
    from station.tui.app import StationApp
    from station.tui.screens.resume import ResumeScreen, SessionTree
    from station.tui.state import TuiOptions

    sessions = tmp_path / "sessions"
    sessions.mkdir()
    stick = tmp_path / "usb-stick"
    stick.mkdir()
    options = TuiOptions(frozen_clock=True, sessions_dir=sessions, state_dir=tmp_path / "st")
    app = StationApp(load_config(None), options,
                     first_screen=lambda: ResumeScreen(root=sessions))
    async with app.run_test(size=SIZE) as pilot:
        await pilot.press("u")
        await pilot.pause()
        tree = app.screen.query_one(SessionTree)
        assert Path(tree.path) == tmp_path
        assert str(tmp_path) in str(app.screen.query_one("#files-title").render())
        assert "action_up" in dir(app.screen) and "up" in footer_actions(app.screen)


# -- setup ------------------------------------------------------------------------------------

@sync
async def test_setup_fields_are_not_cut_at_80_columns(tmp_path) -> None:
    app = broken_cell_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        screen = app.screen
        for field_id, value in (("ind_map", "../indicators/lumel-n31u.toml"),
                                ("sensor_model", "virtual drawstring sensor, 1000 mm")):
            field = screen.query_one(f"#{field_id}", Input)
            field.value = value
            await pilot.pause()
            assert field.content_region.width >= len(value), (field_id, field.content_region)


@sync
async def test_f2_answers_at_once_and_with_the_result(tmp_path) -> None:
    from tests.system.tui.test_tui_support import notifications, wait_for

    app = broken_cell_app(tmp_path)
    async with app.run_test(size=SIZE) as pilot:
        await wait_for(pilot, lambda: not app.screen.busy, 30, "the first device test")
        before = len(notifications(app))
        await pilot.press("f2")
        await pilot.pause()
        assert any("testing" in n for n in notifications(app)[before:]), notifications(app)
        await wait_for(pilot, lambda: not app.screen.busy, 30, "the device test")
        assert any("not answering" in n for n in notifications(app)[before:])
        assert isinstance(app.focused, Input)  # the form, to correct the failing device
