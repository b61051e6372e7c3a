"""Pose planner: constraints, D-optimal selection against random, cable clearance and
visiting order of the default plan, plan files."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.errors import StationError
from station.model.kinematics import Geometry, JointChain
from station.plan.design import (
    PlanSettings,
    candidate_pool,
    condition_number,
    d_optimal,
    feasible,
    make_plan,
    read_plan,
    write_plan,
)
from station.plan.motion import tour_move_times_s
from station.robots import load_robot


@pytest.fixture(scope="module")
def plan120():
    return make_plan(PlanSettings(n=120, seed=0))


def test_planned_120_poses_beat_120_random_poses_of_the_same_cell(plan120):
    assert plan120.n_poses == 120
    assert plan120.random_condition_number is not None
    assert plan120.condition_number < plan120.random_condition_number
    # and not by luck of one draw: better than every one of several random plans
    settings = PlanSettings(n=120, seed=0)
    pool = candidate_pool(settings, 3000, np.random.default_rng(1))
    from station.identify.identifiability import base_parameters
    from station.model.parameters import ParameterLayout
    from station.plan.design import NUISANCE, identification_jacobian

    layout = ParameterLayout.for_robot(load_robot("irb120"))
    jac = identification_jacobian(pool, settings, layout)
    base = base_parameters(jac, list(layout.names), np.arange(31), forced=NUISANCE).base
    rng = np.random.default_rng(2)
    randoms = [condition_number(jac[rng.choice(3000, 120, replace=False)][:, base])
               for _ in range(5)]
    assert plan120.condition_number < min(randoms)


def test_plan_poses_satisfy_every_constraint(plan120):
    settings = PlanSettings()
    ok, reasons = feasible(plan120.joints_deg, settings)
    assert ok.all(), reasons
    assert np.all(np.abs(plan120.joints_deg[:, 4]) >= settings.workspace.min_abs_q5_deg)
    assert len({tuple(q) for q in plan120.joints_deg}) == 120  # no pose twice


def test_feasible_names_the_broken_constraint():
    settings = PlanSettings()
    poses = np.array([
        [0, 0, 0, 0, 0, 0],  # wrist singular
        [0, 0, 0, 0, 30, 0],  # fine (home)
        [170, 0, 0, 0, 30, 0],  # beyond axis 1 limit
    ], float)
    ok, reasons = feasible(poses, settings)
    assert ok.tolist() == [False, True, False]
    assert "wrist" in reasons[0] and "joint limits" in reasons[2]
    narrow = dataclasses.replace(settings, cable_range_mm=(100.0, 110.0))
    ok, reasons = feasible(poses[1:2], narrow)
    assert not ok[0] and "cable" in reasons[0]


def test_d_optimal_exchange_does_not_lose_to_greedy_or_random():
    rng = np.random.default_rng(0)
    rows = rng.normal(size=(400, 6)) * np.array([1, 1, 1, 0.1, 0.1, 5])
    chosen = d_optimal(rows, 20)
    assert len(set(chosen.tolist())) == 20

    def logdet(idx):
        return np.linalg.slogdet(rows[idx].T @ rows[idx])[1]

    greedy_only = d_optimal(rows, 20, max_passes=0)
    assert logdet(chosen) >= logdet(greedy_only) - 1e-9
    assert all(logdet(chosen) > logdet(rng.choice(400, 20, replace=False)) for _ in range(20))


def test_plan_csv_round_trip_and_other_sources(tmp_path, robotcali_csv):
    joints = np.array([[1.23456, -2, 3, 4, 30, -6], [10, 20, -30, 40, -50, 60]], float)
    path = tmp_path / "plan.csv"
    write_plan(joints, path)
    assert path.read_text().splitlines()[0] == "index,q1,q2,q3,q4,q5,q6"
    np.testing.assert_allclose(read_plan(path), np.round(joints, 4))
    robotcali = read_plan(robotcali_csv)
    assert robotcali.shape == (120, 6)


@pytest.mark.parametrize(
    "text, message",
    [
        ("", "empty file"),
        ("index,q1,q2\n0,1,2\n", "missing column"),
        ("index,q1,q2,q3,q4,q5,q6\n0,1,2,x,4,5,6\n", "not a number"),
        ("index,q1,q2,q3,q4,q5,q6\n0,1,2,3,4,5,nan\n", "not finite"),
        ("index,q1,q2,q3,q4,q5,q6\n", "no poses"),
        ("index,q1,q2,q3,q4,q5,q6\n0,200,0,0,0,30,0\n", "joint limits"),
    ],
)
def test_bad_plan_files_are_one_clear_error(tmp_path, text, message):
    path = tmp_path / "bad.csv"
    path.write_text(text)
    with pytest.raises(StationError, match=message):
        read_plan(path)


def test_impossible_workspace_is_a_clear_error():
    settings = PlanSettings(n=10, cable_range_mm=(5000.0, 6000.0), pool_size=50)
    with pytest.raises(StationError, match="cable range"):
        make_plan(settings)


def _frames_from_kinematics(robot, joints_deg):
    """Frames 0..6 (rotation, origin) rebuilt from station.model.kinematics' own forward pass."""
    frames = JointChain(np.radians(joints_deg)).frames(Geometry.nominal(robot))
    n = joints_deg.shape[0]
    rotations = np.empty((7, n, 3, 3))
    rotations[0] = np.eye(3)
    x = np.moveaxis(frames.x_normal, 1, 2)  # (6, N, 3): x is unchanged by Tz, Tx, Rx
    y = np.moveaxis(frames.y_after_alpha, 1, 2)
    rotations[1:, :, :, 0], rotations[1:, :, :, 1] = x, y
    rotations[1:, :, :, 2] = np.cross(x, y)
    origins = np.moveaxis(frames.origins, 1, 2)  # (7, N, 3)
    return rotations, origins


def test_no_pose_of_the_default_plan_comes_near_a_link_by_dense_sampling(plan120):
    settings = PlanSettings(n=120, seed=0)
    robot = load_robot("irb120")
    joints = plan120.joints_deg
    rotations, origins = _frames_from_kinematics(robot, joints)
    hook = np.einsum("nij,j->ni", rotations[6], np.asarray(settings.hook_mm)) + origins[6]
    step_mm = 0.1
    worst = np.inf
    for i in range(joints.shape[0]):
        length = np.linalg.norm(hook[i] - settings.anchor_mm)
        u = np.linspace(0, 1, int(length / step_mm) + 2)[:, None]
        cable = np.asarray(settings.anchor_mm) + u * (hook[i] - settings.anchor_mm)
        for capsule in robot.capsules:
            r, o = rotations[capsule.link, i], origins[capsule.link, i]
            a, b = r @ capsule.start_mm + o, r @ capsule.end_mm + o
            axis = b - a
            t = np.clip((cable - a) @ axis / max(axis @ axis, 1e-12), 0, 1)
            gap = np.min(np.linalg.norm(cable - (a + t[:, None] * axis), axis=1))
            worst = min(worst, gap - capsule.radius_mm)
    # sampled every 0.1 mm: the true distance is at most 0.05 mm below the sampled one
    assert worst - step_mm / 2 >= settings.workspace.cable_clearance_mm - 0.05, worst


def test_default_plan_is_ordered_for_motion_time(plan120):
    q = plan120.joints_deg
    from station.plan.design import motion_profile

    profile = motion_profile(PlanSettings())
    moves = tour_move_times_s(profile, q, PlanSettings().start_deg)
    assert plan120.motion_time_s == pytest.approx(moves.sum())
    assert plan120.motion_time_s < 0.6 * plan120.unordered_motion_time_s
