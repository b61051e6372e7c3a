"""The procedure's front-end hooks on the virtual cell: attended move confirmation,
accept / retake / skip at review, pause / resume and stop, as the TUI will drive them."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from station.collect.procedure import Collector, SessionSubscriber
from station.config.cell import load_config
from station.plan.design import make_plan
from station.run.sim_cell import open_sim, sim_settings
from station.session import PoseFlag, SessionWriter, read_session
from tests.conftest import FIXTURES

pytestmark = pytest.mark.system

TIME_SCALE = 0.01


@pytest.fixture
def cell_and_plan():
    config = load_config(FIXTURES / "cells" / "sim.toml")
    settings = sim_settings(config, seed=8, time_scale=TIME_SCALE)
    plan = make_plan(config.plan_settings(n=30, seed=8), compare_random=False).joints_deg[:6]
    collect = config.collect_settings().time_scaled(TIME_SCALE)
    return config, settings, plan, collect


def test_attended_hooks_confirm_accept_retake_skip_and_stop(tmp_path, cell_and_plan):
    config, settings, plan, collect = cell_and_plan
    cell, devices = open_sim(config, settings, attended=True)
    assert devices.mover is None
    script = {  # plan index -> what the operator does
        0: ["jog", "accept"],
        1: ["skip"],
        2: ["jog", "retake", "accept"],
        3: ["stay", "accept", "skip"],  # not at the target: accept is refused
        4: ["stop"],
    }
    events = []
    try:
        writer = SessionWriter.create(tmp_path / "a.h5", devices.identity, {}, plan)
        collector = Collector(plan, devices.length, devices.joints, None, collect)
        collector.subscribe(SessionSubscriber(writer))
        collector.subscribe(events.append)

        def operator(event):
            if event.kind not in ("awaiting_move", "awaiting_review"):
                return
            action = script[event.plan_index].pop(0)
            if action == "jog":
                cell.jog_to(event.payload.target_deg)
                collector.confirm_moved()
            elif action == "stay":
                collector.confirm_moved()
            else:
                getattr(collector, action)()

        collector.subscribe(operator)
        summary = collector.run()
        writer.close(complete=not summary.stopped)
    finally:
        devices.close()
        cell.stop()

    assert summary.accepted == [0, 2]
    assert set(summary.skipped) == {1, 3}
    assert summary.stopped and summary.stop_reason == "stop requested"
    assert all(not actions for actions in script.values())  # every scripted answer was used
    kinds = [(e.kind, e.plan_index) for e in events]
    assert ("awaiting_move", 0) in kinds and ("awaiting_review", 0) in kinds
    refused = [e for e in events if e.kind == "rejected" and e.plan_index == 3]
    assert refused and "cannot accept" in refused[0].message
    assert "not at the target" in refused[0].message or not refused[0].reasons
    # the real reason first (the checks), then the operator's word: not "retake requested"
    assert "robot not at the target" in summary.skipped[3], summary.skipped[3]
    assert summary.skipped[3].endswith("; skipped by the operator")
    retaken = [e for e in events if e.kind == "rejected" and e.plan_index == 2]
    assert retaken and retaken[0].message.endswith("retake requested by the operator")
    session = read_session(tmp_path / "a.h5")
    assert not session.complete
    assert sorted(session.poses.plan_index.tolist()) == [0, 2]
    row = session.poses.plan_index.tolist().index(2)
    assert session.poses.flags[row] & PoseFlag.RETRIED
    logged = [e.kind for e in session.events]
    assert "skipped" in logged and "stopped" in logged and "rejected" in logged


def test_pause_holds_between_poses_until_resume(tmp_path, cell_and_plan):
    config, settings, plan, collect = cell_and_plan
    cell, devices = open_sim(config, settings)
    events = []
    try:
        collector = Collector(plan[:3], devices.length, devices.joints, devices.mover, collect)
        collector.subscribe(events.append)

        def pause_after_first(event):
            if event.kind == "accepted" and event.plan_index == 0:
                collector.pause()
            if event.kind == "paused":
                assert collector.paused
                threading.Timer(0.3, collector.resume).start()

        collector.subscribe(pause_after_first)
        summary = collector.run()
    finally:
        devices.close()
        cell.stop()
    assert summary.accepted == [0, 1, 2] and not summary.stopped
    kinds = [e.kind for e in events]
    paused, resumed = kinds.index("paused"), kinds.index("resumed")
    assert kinds.index("accepted") < paused < resumed
    gap = events[resumed].time_s - events[paused].time_s
    assert gap >= 0.25
    progress = [e.payload for e in events if e.kind == "progress"]
    assert [p.done for p in progress] == [1, 2, 3]
    assert progress[-1].eta_s == 0.0 and progress[0].eta_s > 0
    assert all(p.last_spread_mm is not None and p.last_spread_mm < 0.05 for p in progress)


def test_unreachable_target_is_skipped_with_the_reason(tmp_path, cell_and_plan):
    config, settings, plan, collect = cell_and_plan
    plan = plan[:2].copy()
    plan[0, 0] = 166.0  # beyond StationMove's axis 1 limit: the controller refuses it
    cell, devices = open_sim(config, settings)
    try:
        collector = Collector(plan, devices.length, devices.joints, devices.mover, collect)
        summary = collector.run()
    finally:
        devices.close()
        cell.stop()
    assert summary.accepted == [1]
    assert "move refused" in summary.skipped[0] and "axis 1" in summary.skipped[0]
    assert np.isfinite(summary.elapsed_s)


def test_joints_sampled_over_rws_on_a_robotware_7_controller(tmp_path, cell_and_plan):
    import dataclasses

    config, settings, plan, collect = cell_and_plan
    config = dataclasses.replace(config, joint_source="rws",
                                 rws=dataclasses.replace(config.rws, rw=7))
    settings = dataclasses.replace(settings, rws_dialect="rw7")
    cell, devices = open_sim(config, settings)
    try:
        assert devices.rws.rw == 7 and devices.rws.url.startswith("https://")
        collector = Collector(plan[:3], devices.length, devices.joints, devices.mover, collect)
        events = []
        collector.subscribe(events.append)
        summary = collector.run()
    finally:
        devices.close()
        cell.stop()
    assert summary.accepted == [0, 1, 2]
    records = [e.payload.record for e in events if e.kind == "accepted"]
    for record in records:
        flange = cell.truth.controller_flange_mm(plan[record.plan_index])[0]
        assert np.max(np.abs(record.cartesian_mm - flange)) <= 0.005 + 1e-9


def test_a_double_key_press_does_not_answer_the_next_pose(tmp_path, cell_and_plan):
    config, settings, plan, collect = cell_and_plan
    cell, devices = open_sim(config, settings, attended=True)
    reviewed = []
    try:
        collector = Collector(plan[:3], devices.length, devices.joints, None, collect)

        def operator(event):
            if event.kind == "awaiting_move":
                cell.jog_to(event.payload.target_deg)
                collector.confirm_moved()
                collector.confirm_moved()  # pressed twice: the second is stale
            elif event.kind == "awaiting_review":
                reviewed.append(event.plan_index)
                if event.plan_index == 0:
                    collector.skip("blocked")
                    collector.skip("blocked")  # pressed twice: must not skip pose 1 unseen
                else:
                    collector.accept()

        collector.subscribe(operator)
        summary = collector.run()
    finally:
        devices.close()
        cell.stop()
    assert summary.accepted == [1, 2]
    assert set(summary.skipped) == {0}
    assert reviewed == [0, 1, 2]  # every pose was shown to the operator
