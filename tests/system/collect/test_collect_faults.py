"""Collection on the virtual cell with faults: 10% corrupted indicator replies, one RWS
503, EGM packet loss. The run completes, and no stored raw sample was taken during a fault
or while the robot moved: checked against the fake indicator's wire log, the cell's
motion log and its hidden truth."""

from __future__ import annotations

import struct

import numpy as np
import pytest

from drivers.indicator import rtu
from station.collect.procedure import Collector, SessionSubscriber
from station.config.cell import load_config
from station.plan.design import make_plan
from station.run.sim_cell import open_sim, sim_settings
from station.session import SessionWriter, read_session
from station.sim import quantize
from tests.conftest import FIXTURES

pytestmark = pytest.mark.system

TIME_SCALE = 0.01
N_POSES = 30


class Recording:
    """Passes a source through unchanged and keeps every reading it returned."""

    def __init__(self, source, method: str) -> None:
        self.source, self.method, self.readings = source, method, []

    def __getattr__(self, name):
        if name != self.method:
            raise AttributeError(name)

        def read():
            reading = getattr(self.source, self.method)()
            self.readings.append(reading)
            return reading

        return read


def _clean_reply_values(wire) -> set[float]:
    """float32 values of the read replies on the wire that passed their CRC."""
    values = set()
    for direction, frame in wire:
        if direction == "reply" and len(frame) == 9 and rtu.crc_ok(frame) and frame[1] == 3:
            values.add(float(struct.unpack(">f", frame[3:7])[0]))
    return values


def test_faulty_run_completes_and_stores_only_clean_samples_at_rest(tmp_path):
    config = load_config(FIXTURES / "cells" / "sim.toml")
    settings = sim_settings(config, seed=5, faults="crc=0.1,rws503=1,egm_loss=0.01",
                            time_scale=TIME_SCALE)
    plan = make_plan(config.plan_settings(n=N_POSES, seed=5)).joints_deg
    cell, devices = open_sim(config, settings, record_wire=200_000)
    events = []
    path = tmp_path / "faults.h5"
    try:
        writer = SessionWriter.create(path, devices.identity, {"test": "faults"}, plan)
        length = Recording(devices.length, "read_length")
        joints = Recording(devices.joints, "read_joints")
        collector = Collector(plan, length, joints, devices.mover,
                              config.collect_settings().time_scaled(TIME_SCALE))
        collector.subscribe(SessionSubscriber(writer))
        collector.subscribe(events.append)
        summary = collector.run()
        writer.close(complete=not summary.stopped)
    finally:
        devices.close()
        cell.stop()

    # the faults did happen
    assert cell.indicator.stats.corrupted > 0.05 * cell.indicator.stats.replies
    assert cell.controller.stats.injected == 1
    assert cell.egm.dropped > 0
    faulted_reads = sum(e.payload.n_faulted for e in events if e.kind == "sampled")
    assert faulted_reads > 0

    # and the run completed
    session = read_session(path)
    assert session.complete
    assert sorted(session.poses.plan_index.tolist()) == list(range(N_POSES))
    assert not summary.skipped

    raw = session.raw
    # every stored sample is a reading the sources took without a fault, and none of the
    # readings taken during a fault (a retried Modbus read, a stale EGM message) is stored
    wall = collector.wall_offset_s
    assert len(length.readings) == len(joints.readings)  # the procedure reads in pairs
    pairs = list(zip(length.readings, joints.readings, strict=True))
    clean = {(lr.time_s + wall, lr.length_mm) for lr, jr in pairs if not (lr.faulted or jr.faulted)}
    faulted = {(lr.time_s + wall, lr.length_mm) for lr, jr in pairs if lr.faulted or jr.faulted}
    assert sum(lr.faulted for lr, _ in pairs) > 0.03 * len(pairs)
    stored = set(zip(raw.time_s.tolist(), raw.length_mm.tolist(), strict=True))
    assert stored <= clean
    assert not stored & faulted
    # and each stored value went over the wire in a reply with a good CRC
    assert set(raw.length_mm.tolist()) <= _clean_reply_values(cell.indicator.wire)

    # no stored sample was taken while the robot moved, and each is the truth plus noise
    moves = cell.motion.moves
    starts = np.array([m.start_wall_s for m in moves])
    ends = np.array([m.end_wall_s for m in moves])
    for t in raw.time_s:
        assert not np.any((starts <= t) & (t <= ends)), f"sample at {t} during a move"
    truth = np.array([cell.true_length_at(t) for t in raw.time_s])
    residual = raw.length_mm - truth
    assert np.max(np.abs(residual)) < 6 * settings.length_noise_mm
    assert np.std(residual) == pytest.approx(settings.length_noise_mm, rel=0.15)
    # the joints stored with each sample are the readout of the robot at rest at the target
    # (within one count: the last of the ring-down can tip a reading that sits on a half step)
    step = settings.joint_resolution_deg
    for row in range(session.n_poses):
        pose = raw.for_pose(row)
        expected = quantize(plan[session.poses.plan_index[row]], step)
        assert np.max(np.abs(pose.joints_deg - expected)) <= step + 1e-9
