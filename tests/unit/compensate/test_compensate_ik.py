"""The IRB 120's closed-form inverse kinematics and confdata, and the calibrated IK."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from station.benchmarks.ik import clear_of_singularities
from station.compensate import ik
from station.compensate.calibrated_ik import solve_pose
from station.compensate.frames import matrix_to_quaternion, rotation_error, rz
from station.compensate.pose import forward_pose, with_tool
from station.model.kinematics import Geometry
from station.robots import load_robot
from tests.compensation import truth_calibration

ROBOT = load_robot("irb120")
NOMINAL = Geometry.nominal(ROBOT)
QUADRANTS = {  # the quadrants each axis can be in within the joint limits
    axis: range(int(np.floor(ROBOT.joint_min_deg[axis] / 90)),
                int(np.floor(ROBOT.joint_max_deg[axis] / 90)) + 1)
    for axis in (0, 3, 5)
}


def _random_joints(rng: np.random.Generator, n: int) -> np.ndarray:
    return rng.uniform(ROBOT.joint_min_deg, ROBOT.joint_max_deg, (n, 6))


def _every_quadrant_combination(rng: np.random.Generator, per: int) -> np.ndarray:
    """`per` random poses for each (cf1, cf4, cf6) the joint limits allow."""
    poses = []
    for cf1, cf4, cf6 in itertools.product(QUADRANTS[0], QUADRANTS[3], QUADRANTS[5]):
        q = _random_joints(rng, per)
        for axis, cf in ((0, cf1), (3, cf4), (5, cf6)):
            low = max(cf * 90.0, ROBOT.joint_min_deg[axis])
            high = min((cf + 1) * 90.0, ROBOT.joint_max_deg[axis])
            q[:, axis] = rng.uniform(low, high, per)
        poses.append(q)
    return np.concatenate(poses)


def test_tool0_at_the_zero_pose_is_the_controllers():
    # ABB: the IRB 120's tool0 at all-zero joints is [[374,0,630],[0.70711,0,0.70711,0]]
    pose = forward_pose(np.zeros((1, 6)), NOMINAL)
    quaternion = matrix_to_quaternion(pose.rotation @ rz(ROBOT.tool0_rz_rad))[0]
    np.testing.assert_allclose(pose.position_mm[0], [374.0, 0.0, 630.0], atol=1e-9)
    np.testing.assert_allclose(quaternion, [np.sqrt(0.5), 0.0, np.sqrt(0.5), 0.0], atol=1e-12)


@pytest.mark.parametrize(
    ("joints", "expected"),
    [
        ([0, 0, 0, 0, 30, 0], [0, 0, 0, 0]),
        ([0, 0, 0, 0, -30, 0], [0, 0, 0, 1]),  # axis 5 negative
        ([-10, 0, 0, -100, 30, 200], [-1, -2, 2, 0]),  # quadrants floor(q / 90)
        ([100, 30, -90, 0, 30, -370], [1, 0, -5, 2]),  # q3 < -76.95: behind the lower arm
        ([0, -100, 0, 0, 30, 0], [0, 0, 0, 4]),  # leaning back: wrist centre behind axis 1
    ],
)
def test_confdata(joints, expected):
    assert ik.confdata(ROBOT, np.radians([joints]))[0].tolist() == expected


def test_closed_form_returns_every_configuration_and_matches_fk():
    rng = np.random.default_rng(12)
    q = np.radians(np.concatenate([_random_joints(rng, 10_000 - 1600),
                                   _every_quadrant_combination(rng, 10)]))
    assert q.shape[0] == 10_000
    pose = forward_pose(q, NOMINAL)
    solutions, valid = ik.inverse_kinematics(ROBOT, pose.rotation, pose.position_mm)
    assert solutions.shape == (10_000, 8, 6)
    assert valid.all()  # a_1 = 0: both sides of axis 1 are as far from axis 2
    back = forward_pose(solutions[valid], NOMINAL)
    target_p = np.repeat(pose.position_mm[:, None], 8, axis=1)[valid]
    target_r = np.repeat(pose.rotation[:, None], 8, axis=1)[valid]
    assert np.max(np.linalg.norm(back.position_mm - target_p, axis=1)) <= 1e-9
    assert np.max(rotation_error(back.rotation, target_r)[1]) <= 1e-12
    # the eight are distinct configurations: each one's confdata cfx is its index
    cfx = ik.confdata(ROBOT, solutions[valid])[:, 3]
    index = np.broadcast_to(np.arange(8), valid.shape)[valid]
    assert np.mean(cfx == index) > 0.999  # (a pose exactly at a singularity may tie)

    # the confdata of each pose selects exactly that pose, quadrants of 1, 4, 6 included
    conf = ik.confdata(ROBOT, q)
    joints, ok = ik.solve(ROBOT, pose.rotation, pose.position_mm, conf)
    assert ok.all()
    assert np.max(np.abs(np.degrees(joints - q))) < 1e-6
    combinations = {tuple(c) for c in conf[:, :3]}
    assert combinations == set(itertools.product(QUADRANTS[0], QUADRANTS[3], QUADRANTS[5]))


def test_a_confdata_the_pose_cannot_have_is_reported():
    q = np.radians([[10.0, 20.0, -30.0, 40.0, 50.0, 60.0]])
    pose = forward_pose(q, NOMINAL)
    wrong_quadrant = np.array([[1, 0, 0, 0]])  # axis 1 at 10 deg is in quadrant 0
    _, ok = ik.solve(ROBOT, pose.rotation, pose.position_mm, wrong_quadrant)
    assert not ok[0]
    far = pose.position_mm + np.array([[2000.0, 0.0, 0.0]])
    _, ok = ik.solve(ROBOT, pose.rotation, far, np.array([[0, 0, 0, 0]]))
    assert not ok[0]


def test_calibrated_ik_reproduces_the_intended_pose():
    calibration = truth_calibration(seed=1)
    hook = calibration.values[27:30]
    nominal = with_tool(NOMINAL, hook)
    calibrated = calibration.layout.geometry(calibration.values)
    rng = np.random.default_rng(7)
    q_deg = _random_joints(rng, 1500)
    # 10 deg clear of the elbow and 5 deg of the wrist singularity, the wrist centre 50 mm
    # clear of axis 1: closer in, the true robot may not reach the nominal pose in the same
    # configuration (tested below), or only with a large turn of the axes that trade there
    q_deg = q_deg[clear_of_singularities(ROBOT, q_deg)][:1000]
    assert q_deg.shape[0] == 1000
    intended = forward_pose(np.radians(q_deg), nominal)
    result = solve_pose(calibrated, intended.position_mm, intended.rotation, np.radians(q_deg))
    assert result.converged.all()
    reached = forward_pose(result.joints_rad, calibrated)
    assert np.max(np.linalg.norm(reached.position_mm - intended.position_mm, axis=1)) <= 1e-6
    angle = rotation_error(reached.rotation, intended.rotation)[1]
    assert np.degrees(np.max(angle)) <= 1e-6
    # a correction, not another configuration: median a few tenths of a degree (more for
    # axes 4 and 6 near the wrist singularity, where they trade)
    correction = np.abs(np.degrees(result.joints_rad) - q_deg)
    assert np.median(correction.max(axis=1)) < 0.5 and correction.max() < 10.0
    after = ik.confdata(ROBOT, result.joints_rad)[:, 3]
    assert np.array_equal(after, ik.confdata(ROBOT, np.radians(q_deg))[:, 3])


def test_calibrated_ik_says_when_the_true_robot_cannot_reach():
    calibration = truth_calibration(seed=0)
    calibrated = calibration.layout.geometry(calibration.values)
    q = np.radians([[3.9, 99.1, -84.1, 143.6, -45.2, -61.3]])  # 7 deg past the elbow singularity
    intended = forward_pose(q, with_tool(NOMINAL, calibration.values[27:30]))
    result = solve_pose(calibrated, intended.position_mm, intended.rotation, q)
    assert not result.converged[0]
    assert result.position_error_mm[0] > 1e-3
