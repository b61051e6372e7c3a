"""The closed-form IK of every robot file and the calibrated IK on top of it: 500 random
poses per robot, every configuration (`station bench ik --robot all` runs 10,000)."""

from __future__ import annotations

import numpy as np
import pytest

from station.benchmarks.ik import family_check
from station.compensate import ik, irb120_ik
from station.compensate.pose import forward_pose
from station.errors import StationError
from station.model.kinematics import Geometry
from station.robots import load_robot

FAMILY = ["irb120", "irb1200", "irb1600", "irb2600", "irb4600", "irb6700"]
TOLERANCE_MM, TOLERANCE_DEG = 1e-6, 1e-6


@pytest.mark.parametrize("key", FAMILY)
def test_every_configuration_of_500_poses_and_the_calibrated_ik(key):
    doc = family_check(load_robot(key), n=500, seed=3)
    closed, calibrated = doc["closed_form"], doc["calibrated"]
    # every pose has its own configuration and more: at least 4 of 8 (the far side of
    # axis 1 is out of reach for part of the workspace when a_1 > 0)
    assert closed["solutions"] >= 4 * 500 and min(closed["per_configuration"]) > 0
    assert closed["max_position_error_mm"] <= TOLERANCE_MM
    assert closed["max_rotation_error_deg"] <= TOLERANCE_DEG
    assert closed["cfx_matches_index"] > 0.999  # each solution is the configuration it says
    # the calibrated robot reaches its own poses in their own configuration, but for a
    # few at the singularities (the wrist centre on axis 1, where the nominal start's q1
    # is far off); from starts clear of them all but a few at the edge of reach (where the
    # two elbow configurations meet, the calibrated robot may reach the target in one only)
    assert calibrated["own_configuration"] >= 495
    assert calibrated["own_converged"] >= 0.99 * calibrated["own_configuration"]
    assert calibrated["converged_clear"] >= 0.995 * calibrated["clear_of_singularities"]
    assert calibrated["converged"] >= 0.95 * calibrated["starts"]
    assert calibrated["max_position_error_mm"] <= TOLERANCE_MM
    assert calibrated["max_rotation_error_deg"] <= TOLERANCE_DEG


@pytest.mark.parametrize("key", FAMILY)
def test_confdata_selects_the_pose_it_came_from(key):
    robot = load_robot(key)
    rng = np.random.default_rng(5)
    q = np.radians(rng.uniform(robot.joint_min_deg, robot.joint_max_deg, (500, 6)))
    pose = forward_pose(q, Geometry.nominal(robot))
    joints, ok = ik.solve(robot, pose.rotation, pose.position_mm, ik.confdata(robot, q))
    assert ok.all()
    assert np.max(np.abs(np.degrees(joints - q))) < 1e-6
    assert ik.within_limits(robot, joints + 1e-12 * np.sign(-joints)).all()


def test_a_target_out_of_reach_is_not_a_solution():
    robot = load_robot("irb6700")
    rotation = np.eye(3)[None]
    _, valid = ik.inverse_kinematics(robot, rotation, np.array([[5000.0, 0.0, 500.0]]))
    assert not valid.any()


def test_another_chain_is_refused_with_the_family_named():
    robot = load_robot("irb120")
    twisted = type(robot)(**{**robot.__dict__, "alpha_rad": np.radians([90.0, 0, -90, 90, -90, 0])})
    with pytest.raises(StationError, match="offset shoulder and a spherical wrist"):
        ik.check_structure(twisted)


def test_the_old_module_name_still_works():
    assert irb120_ik.solve is ik.solve and irb120_ik.confdata is ik.confdata
