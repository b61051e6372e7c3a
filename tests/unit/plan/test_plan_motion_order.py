"""Motion-time model (synchronised trapezoids) and the tour ordering of a plan."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from station.plan.motion import (
    MotionProfile,
    collection_time,
    progress,
    tour_move_times_s,
)
from station.plan.order import nearest_neighbour, order_tour, path_cost
from station.robots import load_robot
from station.sim.motion import Motion, MotionSettings

PROFILE = MotionProfile(np.array([60.0, 60, 60, 80, 80, 100]),
                        np.array([240.0, 240, 240, 320, 320, 400]))


def test_move_time_is_the_slowest_axis_trapezoid():
    home = np.zeros(6)
    # axis 1, 90 deg: cruise, T = D/v + v/a = 1.5 + 0.25
    assert PROFILE.move_time_s(home, [90, 0, 0, 0, 0, 0]) == pytest.approx(1.75)
    # axis 1, 6 deg < v^2/a = 15 deg: a triangle, T = 2 sqrt(D/a)
    assert PROFILE.move_time_s(home, [6, 0, 0, 0, 0, 0]) == pytest.approx(2 * np.sqrt(6 / 240))
    # axis 6 travels furthest but is faster: axis 1's 90 deg still decides
    assert PROFILE.move_time_s(home, [90, 0, 0, 0, 0, 120]) == pytest.approx(1.75)
    assert PROFILE.move_time_s(home, [0, 0, 0, 0, 0, 200]) == pytest.approx(2.0 + 0.25)
    times = PROFILE.time_matrix_s(np.array([home, [90, 0, 0, 0, 0, 0], [6, 0, 0, 0, 0, 0]]))
    np.testing.assert_allclose(times, times.T)
    assert times[1, 2] == pytest.approx(84 / 60 + 0.25)


def test_profile_shape_is_continuous_and_reaches_the_target():
    for r in (0.1, 0.3, 0.5):
        u = np.linspace(0, 1, 2001)
        s = progress(u, r)
        assert s[0] == 0.0 and s[-1] == pytest.approx(1.0)
        assert np.all(np.diff(s) >= 0)
        assert np.max(np.abs(np.diff(s))) < 2.0 / 2000 / (1 - r)  # no jump
        # cruising speed ds/du = 1 / (1 - r) in the middle
        mid = (u > r + 0.01) & (u < 1 - r - 0.01)
        if mid.any():
            np.testing.assert_allclose(np.gradient(s, u)[mid], 1 / (1 - r), rtol=1e-6)


def test_virtual_robot_moves_as_the_planner_estimates():
    motion = Motion([0, 0, 0, 0, 30, 0], MotionSettings(time_scale=0.01, profile=PROFILE))
    target = np.array([90.0, 10, 0, 0, 30, 0])
    move = motion.move(target, wait=False)
    expected = PROFILE.move_time_s([0, 0, 0, 0, 30, 0], target) * 0.01
    assert move.end_s - move.start_s == pytest.approx(expected)
    middle = motion.joints_at((move.start_s + move.end_s) / 2)
    np.testing.assert_allclose(middle[:2], [45.0, 5.0], atol=1e-9)  # symmetric profile


def test_tour_is_optimal_on_a_small_instance_and_starts_at_the_start():
    rng = np.random.default_rng(4)
    poses = rng.uniform(-120, 120, (8, 6))
    cost = PROFILE.time_matrix_s(poses)
    path = order_tour(cost, 0, restarts=4, seed=1)
    assert path[0] == 0 and sorted(path.tolist()) == list(range(8))
    best = min(path_cost(cost, np.array((0, *p))) for p in itertools.permutations(range(1, 8)))
    assert path_cost(cost, path) == pytest.approx(best)


def test_tour_beats_nearest_neighbour_and_avoids_penalised_moves():
    rng = np.random.default_rng(5)
    poses = rng.uniform(-150, 150, (60, 6))
    cost = PROFILE.time_matrix_s(poses)
    greedy = path_cost(cost, nearest_neighbour(cost, 0))
    path = order_tour(cost, 0, restarts=2)
    assert path_cost(cost, path) < greedy
    # forbid every move the tour used: the next tour finds another way round
    penalty = cost.copy()
    penalty[path[:-1], path[1:]] += 1e4
    penalty[path[1:], path[:-1]] += 1e4
    other = order_tour(penalty, 0, restarts=2)
    assert path_cost(penalty, other) < 1e4


def test_collection_time_adds_moves_settling_and_sampling():
    poses = np.array([[10.0, 0, 0, 0, 30, 0], [10.0, 20, 0, 0, 30, 0]])
    moves = tour_move_times_s(PROFILE, poses, start_deg=(0, 0, 0, 0, 30, 0))
    assert moves.shape == (2,)
    estimate = collection_time(PROFILE, poses, settle_window_s=0.3, n_samples=20,
                               start_deg=(0, 0, 0, 0, 30, 0), reading_s=0.01)
    assert estimate.move_s == pytest.approx(moves.sum())
    assert estimate.sample_s == pytest.approx(2 * 20 * 0.01)
    assert estimate.total_s == pytest.approx(estimate.move_s + estimate.settle_s +
                                             estimate.sample_s)


def test_robot_file_motion_limits_scale_with_the_cell_fraction():
    robot = load_robot("irb120")
    profile = MotionProfile.for_robot(robot, 0.24)
    np.testing.assert_allclose(profile.speed_deg_s[:3], 60.0)
    np.testing.assert_allclose(profile.speed_deg_s, 0.24 * robot.max_speed_deg_s)


def test_time_left_counts_the_moves_still_to_make_and_the_measured_dwell():
    from station.plan.motion import TimeLeft

    poses = np.array([[30.0, 0, 0, 0, 30, 0], [60.0, 0, 0, 0, 30, 0], [0.0, 0, 0, 0, 30, 0]])
    model = TimeLeft(PROFILE, poses, [0, 1, 2], dwell_estimate_s=1.0,
                     start_deg=(0, 0, 0, 0, 30, 0), time_scale=0.5)
    moves = tour_move_times_s(PROFILE, poses, (0, 0, 0, 0, 30, 0)) * 0.5
    assert model.total_s() == pytest.approx(moves.sum() + 3 * 0.5)
    # one pose done in its move plus 2 s: the rest at that dwell
    assert model.left_s(1, moves[0] + 2.0) == pytest.approx(moves[1:].sum() + 2 * 2.0)
    assert model.left_s(3, 99.0) == 0.0
