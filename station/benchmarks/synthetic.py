"""Synthetic cable-length poses from known true parameters (for the speed benchmark).

Random joint angles uniform inside the robot's joint limits (less a margin), realistic
parameter deviations (0.3 mm on lengths, 0.03 deg on angles), a cable anchor beside the
robot, lengths from the `joints` model plus N(0, noise) and joints read out rounded, as a
real controller would. The controller position is the nominal model at the unrounded
joints, so the cartesian model applies too. Seeded: the same seed gives the same poses.
"""

from __future__ import annotations

import numpy as np

from station.model.data import PoseData
from station.model.kinematics import Geometry, forward_position_mm
from station.model.measurement import CableModel
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, ParameterLayout
from station.robots import load_robot

ANCHOR_MM = (450.0, -350.0, 50.0)
HOOK_MM = (5.0, -3.0, 40.0)
CABLE_ZERO_MM = 12.0
JOINT_MARGIN = 0.1  # fraction of each joint's range kept clear of the limits
WRIST_ROLL_DEG = 180.0  # axis 6 may turn +/-400 deg; one turn covers it


def true_values(layout: ParameterLayout, rng: np.random.Generator) -> np.ndarray:
    """A full parameter vector (31,) of plausible deviations, anchor, hook and cable zero."""
    units = np.array(layout.units)
    values = rng.normal(size=units.size) * np.where(units == "deg", np.radians(0.03), 0.3)
    values[ANCHOR] = ANCHOR_MM
    values[HOOK] = HOOK_MM
    values[CABLE_ZERO] = CABLE_ZERO_MM
    return values


def measured_poses(
    truth: np.ndarray,
    n_poses: int,
    rng: np.random.Generator,
    noise_mm: float = 0.02,
    joint_resolution_deg: float = 0.01,
    robot: str = "irb120",
) -> tuple[PoseData, np.ndarray]:
    """(measured poses, their true lengths in mm) for n_poses random poses of `truth`."""
    layout = ParameterLayout.for_robot(load_robot(robot))
    low, high = layout.robot.joint_min_deg, layout.robot.joint_max_deg
    margin = JOINT_MARGIN * (high - low)
    q_true = rng.uniform(low + margin, high - margin, size=(n_poses, 6))
    q_true[:, 5] = rng.uniform(-WRIST_ROLL_DEG, WRIST_ROLL_DEG, n_poses)
    exact = PoseData(q_true, np.ones(n_poses))
    true_length = CableModel(layout, exact, "joints").predict(truth)
    cartesian = forward_position_mm(np.radians(q_true), Geometry.nominal(layout.robot))
    data = PoseData(
        joints_deg=np.round(q_true / joint_resolution_deg) * joint_resolution_deg,
        length_mm=true_length + rng.normal(0.0, noise_mm, n_poses),
        cartesian_mm=np.round(cartesian, 2),
        source=f"synthetic ({n_poses} poses)",
    )
    return data, true_length


def synthetic_poses(
    n_poses: int,
    seed: int = 0,
    noise_mm: float = 0.02,
    joint_resolution_deg: float = 0.01,
    robot: str = "irb120",
) -> tuple[PoseData, np.ndarray]:
    """(measured poses, true parameter vector) for n_poses random poses."""
    layout = ParameterLayout.for_robot(load_robot(robot))
    rng = np.random.default_rng(seed)
    truth = true_values(layout, rng)
    data, _ = measured_poses(truth, n_poses, rng, noise_mm, joint_resolution_deg, robot)
    return data, truth
