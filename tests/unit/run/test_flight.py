"""The flight's delivery in blocks and the restart point of a killed flight."""

from __future__ import annotations

import numpy as np
import pytest

from station.model.timing import JointStream, Readings
from station.plan.design import PlanSettings, motion_profile
from station.plan.flying import FlyingPath
from station.run.flight import delivery_blocks, restart_point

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
