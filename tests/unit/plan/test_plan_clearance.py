"""Cable clearance: segment distances, a pose and a move that are refused (the default plan
checked by dense sampling is in test_plan.py, beside the plan it checks)."""

from __future__ import annotations

import numpy as np
import pytest

from station.errors import StationError
from station.plan.clearance import check_moves, check_poses, segment_distance
from station.plan.design import PlanSettings, check_plan_clearance, feasible
from station.robots import load_robot

# A pose inside every other constraint whose cable runs through the forearm (link 3).
THROUGH_LINK_3 = [80.4, 47.2, -96.0, 124.6, 109.5, 123.2]


def test_segment_distance_matches_brute_force():
    rng = np.random.default_rng(0)
    ends = rng.normal(size=(300, 4, 3)) * 100
    ends[:10, 1] = ends[:10, 0]  # some segments are points
    exact = segment_distance(ends[:, 0], ends[:, 1], ends[:, 2], ends[:, 3])
    s = np.linspace(0, 1, 401)[:, None]
    for k in range(0, 300, 7):
        a = ends[k, 0] + s * (ends[k, 1] - ends[k, 0])
        b = ends[k, 2] + s * (ends[k, 3] - ends[k, 2])
        sampled = np.min(np.linalg.norm(a[:, None] - b[None], axis=2))
        assert exact[k] <= sampled + 1e-9
        assert sampled - exact[k] < 0.05 * np.linalg.norm(ends[k]) / 10


def test_a_plan_with_the_cable_through_link_3_is_refused_naming_the_pose():
    settings = PlanSettings()
    robot = load_robot("irb120")
    check = check_poses(robot, [THROUGH_LINK_3], settings.anchor_mm, settings.hook_mm, 20.0)
    assert not check.ok[0] and robot.capsules[int(check.capsule[0])].link == 3
    ok, reasons = feasible(np.array([THROUGH_LINK_3]), settings)
    assert not ok[0] and "link 3" in reasons[0]
    plan = np.array([[0.0, 20, 0, 0, 40, 0], [20.0, 20, 0, 0, 40, 0], [20.0, 30, 10, 0, 40, 0]])
    check_plan_clearance(plan, settings)  # clear poses, clear moves
    bad = np.insert(plan, 2, THROUGH_LINK_3, axis=0)
    with pytest.raises(StationError, match=r"user\.csv: pose 2 .*link 3"):
        check_plan_clearance(bad, settings, "user.csv")


def test_a_move_that_sweeps_the_cable_through_the_arm_is_refused():
    settings = PlanSettings()
    robot = load_robot("irb120")
    # both ends clear, but the wrist turns through q5 = 0 and swings the cable across it
    a, b = [-139.0, -95, -14, -84, -34, -88], [-137.0, -99, -6, -29, 40, -111]
    ends = check_poses(robot, [a, b], settings.anchor_mm, settings.hook_mm, 20.0)
    assert ends.ok.all()
    move = check_moves(robot, [a], [b], settings.anchor_mm, settings.hook_mm, 20.0)
    assert not move.ok[0] and robot.capsules[int(move.capsule[0])].link == 4
    with pytest.raises(StationError, match="the move from pose 0 to pose 1"):
        check_plan_clearance(np.array([a, b]), PlanSettings(start_deg=tuple(a)))
