"""The flying plan: a timed path through D-optimal poses within the robot's, the sensor's
and the cable's limits."""

from __future__ import annotations

import numpy as np
import pytest

from station.errors import StationError
from station.plan.design import PlanSettings, motion_profile
from station.plan.flying import FlyingPath, make_flying_plan


def test_path_passes_its_waypoints_within_the_axis_limits() -> None:
    settings = PlanSettings()
    q = np.array([[0, 0, 0, 0, 30, 0], [30, 10, -10, 40, 50, 60], [-20, 20, 10, -30, 60, -90]],
                 float)
    path = FlyingPath(q, motion_profile(settings))
    assert np.allclose(path.joints_at(path.knot_times_s), q, atol=1e-9)
    t, joints = path.samples(0.001)
    speed = np.abs(np.gradient(joints, t, axis=0))
    assert np.all(speed <= motion_profile(settings).speed_deg_s * 1.01)


def test_flying_plan_keeps_the_cable_limits() -> None:
    plan = make_flying_plan(PlanSettings(), 15.0, 1000.0)
    assert plan.check.ok
    assert plan.check.min_clearance_mm >= plan.check.required_clearance_mm
    assert plan.flying_s <= 15.0 + 1e-6 and plan.n_waypoints >= 4
    with pytest.raises(StationError, match="must be > 0"):
        make_flying_plan(PlanSettings(), -1.0)
    with pytest.raises(StationError, match="cable moves"):
        make_flying_plan(PlanSettings(), 15.0, 10.0)


def test_a_long_flying_plan_fills_its_duration() -> None:
    # a larger D-optimal plan's tour has shorter moves: the plan grows until it fills it
    plan = make_flying_plan(PlanSettings(), 120.0, 1000.0)
    assert 0.9 * 120.0 <= plan.flying_s <= 120.0 + 1e-6
    assert plan.check.ok
