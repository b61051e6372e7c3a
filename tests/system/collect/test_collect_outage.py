"""`station collect --sim` with the indicator's cable pulled mid-run and plugged back ~1 s
later: the procedure waits for it instead of skipping poses, says so on stderr, logs the
outage in the session, and every plan pose is stored exactly once."""

from __future__ import annotations

import io
import threading

import numpy as np
import pytest

import station.run.sim_cell as wiring
from station.commands.collect import ProgressPrinter
from station.config.cell import load_config
from station.plan.design import make_plan
from station.run.collection import CollectRequest, SimRequest, collect_session
from station.session import read_session
from tests.conftest import FIXTURES

pytestmark = pytest.mark.system

N_POSES = 8
UNPLUG_AT = 3  # pull the cable once this many poses are done
OUTAGE_S = 1.0


class PullingCable(io.StringIO):
    """The progress stream: when pose UNPLUG_AT is reported done, unplug the virtual
    indicator (on the procedure's thread, so the next pose surely meets the outage) and
    plug it back OUTAGE_S later from a timer."""

    def __init__(self, cells: list) -> None:
        super().__init__()
        self.cells = cells
        self.timer: threading.Timer | None = None

    def write(self, text: str) -> int:
        if self.timer is None and f"pose {UNPLUG_AT} of {N_POSES}" in text:
            cell = self.cells[0]  # the virtual cell's process
            cell.unplug_indicator()
            self.timer = threading.Timer(OUTAGE_S, cell.replug_indicator)
            self.timer.start()
        return super().write(text)


def test_pulled_indicator_cable_is_waited_for_and_no_pose_is_lost(tmp_path, monkeypatch):
    config = load_config(FIXTURES / "cells" / "sim.toml")
    plan = make_plan(config.plan_settings(n=30, seed=4), compare_random=False).joints_deg[:N_POSES]
    cells: list = []
    real_open_sim = wiring.open_sim

    def open_sim_keeping_the_cell(*args, **kwargs):
        cell, devices = real_open_sim(*args, **kwargs)
        cells.append(cell)
        return cell, devices

    monkeypatch.setattr(wiring, "open_sim", open_sim_keeping_the_cell)
    stream = PullingCable(cells)
    out = tmp_path / "outage.h5"
    try:
        outcome = collect_session(
            CollectRequest(cell=config, plan_joints_deg=plan,
                           sim=SimRequest(seed=4, time_scale=0.01)),
            out, [ProgressPrinter(stream)])
        summary, complete = outcome.summary, outcome.complete
    finally:
        if stream.timer is not None:
            stream.timer.cancel()
    assert stream.timer is not None, "the cable was never pulled"
    assert stream.timer.finished.is_set()  # plugged back before the run ended

    assert complete and not summary.stopped
    assert summary.skipped == {}
    session = read_session(out)
    assert session.complete
    assert sorted(session.poses.plan_index.tolist()) == list(range(N_POSES))
    assert np.all(session.poses.length_spread_mm < 0.05)
    kinds = [e.kind for e in session.events]
    assert "skipped" not in kinds
    assert kinds.count("device_lost") == 1 and kinds.count("device_back") == 1
    lost = next(e.message for e in session.events if e.kind == "device_lost")
    back = next(e.message for e in session.events if e.kind == "device_back")
    assert lost.startswith("outage: indicator: ") and "no reply" in lost
    assert back.startswith("indicator answers again after ")

    lines = stream.getvalue().splitlines()
    waiting = [x for x in lines if "waiting for it to come back" in x]
    assert len(waiting) == 1 and waiting[0].startswith("indicator: ")
    assert "(Ctrl-C stops after this pose)" in waiting[0]
    assert sum("indicator answers again" in x for x in lines) == 1
