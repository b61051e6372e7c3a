"""The flight's delivery in blocks and the restart point of a killed flight."""

from __future__ import annotations

import numpy as np
import pytest

from station.model.flight_timing import JointStream, Readings
from station.plan.design import PlanSettings, motion_profile
from station.plan.flying import FlyingPath
from station.run.flying.flight import delivery_blocks, restart_point

WAYPOINTS = np.array([[0.0, 0, 0, 0, 30, 0], [20, 10, 0, 0, 30, 0], [-10, 0, 5, 0, 40, 0],
                      [5, 5, 5, 5, 35, 5]])


def test_blocks_hold_every_sample_once_in_order() -> None:
    t = 1000.0 + np.arange(0.0, 3.7, 0.004)
    stream = JointStream(t, np.zeros((t.size, 6)), np.zeros((t.size, 3)))
    host = np.arange(999.99, 1003.7, 0.005)
    readings = Readings(host, np.ones(host.size))
    blocks = delivery_blocks(stream, readings, offset_ms=10.0)
    assert len(blocks) == 3  # 3.7 s: the last block takes the remainder
    np.testing.assert_array_equal(np.concatenate([b[1].time_s for b in blocks]), t)
    np.testing.assert_array_equal(np.concatenate([b[2].time_s for b in blocks]), host)
    assert [b[0] for b in blocks] == pytest.approx([1001.0, 1002.0, t[-1]])


def test_a_restart_goes_back_to_the_start_of_the_move_it_stopped_in() -> None:
    path = FlyingPath(WAYPOINTS, motion_profile(PlanSettings()))
    knots = path.knot_times_s
    assert restart_point(path, [], None) == (0.0, 0.0)
    piece = {"path_start_s": 0.0, "controller_start_s": 1000.0}
    inside_second = 1000.0 + 0.5 * (knots[1] + knots[2])
    start, reached = restart_point(path, [piece], inside_second)
    assert start == pytest.approx(knots[1]) and reached == pytest.approx(inside_second - 1000.0)
    # a second restart counts from the piece that ran last
    again = {"path_start_s": float(knots[1]), "controller_start_s": 2000.0}
    start, _ = restart_point(path, [piece, again], 2000.0 + (knots[2] - knots[1]) + 0.01)
    assert start == pytest.approx(knots[2])


def test_a_complete_flight_is_not_flown_again_on_resume(tmp_path) -> None:
    from station.run.flying.flight import fly_into
    from station.session.streams import read_streams
    from station.sim.cell import SimSettings, VirtualCell
    from station.sim.flying import FlightTiming

    path = FlyingPath(WAYPOINTS, motion_profile(PlanSettings()))
    cell, timing = VirtualCell(SimSettings(seed=0)), FlightTiming()
    out = tmp_path / "flying.h5"
    first = fly_into(path, cell, timing, out, config_json={}, seed=0, time_scale=0.0,
                     report=lambda _: None)
    assert first.restarts == 0 and first.robot_time_s == pytest.approx(path.duration_s)
    stored = read_streams(out)
    told: list[str] = []
    again = fly_into(path, cell, timing, out, config_json={}, seed=0, time_scale=0.0,
                     resume=True, report=told.append)
    assert again.robot_time_s == 0.0 and again.restarts == 0
    assert again.total_robot_time_s == pytest.approx(first.total_robot_time_s, abs=0.01)
    assert "complete" in told[0]
    np.testing.assert_array_equal(read_streams(out).readings.time_s, stored.readings.time_s)
