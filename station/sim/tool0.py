r"""tool0's pose and the robot configuration number cfx, as an ABB controller reports them.

The controller computes them with its nominal model. Its tool0 frame is DH frame 6 turned
about its z axis by the robot file's `[flange] tool0_rz_deg` (the IRB 120: half a turn):
R_tool0 = R_6 Rz(180 deg). At the IRB 120's home (all joints 0) that gives tool0 at
[374, 0, 630] mm with z along the base x axis and the quaternion [0.7071068, 0, 0.7071068, 0]
(q1 scalar first, q1 >= 0), the robtarget RobotStudio shows there.

The quaternion and cfx are the compensation's own (`station.compensate.frames.
matrix_to_quaternion`, `station.compensate.ik.confdata`), so the fakes report what
the RAPID module the station writes would say. Reference: ABB Technical reference manual
RAPID, data type confdata (table of cfx).
"""

from __future__ import annotations

import numpy as np

from station.compensate.frames import matrix_to_quaternion, rz
from station.compensate.ik import confdata
from station.model.kinematics import Geometry, JointChain
from station.robots import Robot


def tool0_pose(joints_deg: np.ndarray, robot: Robot) -> tuple[np.ndarray, np.ndarray,
                                                               np.ndarray]:
    """(position_mm (N, 3), quaternion (N, 4) scalar first, cfx (N,)) of tool0, from the
    nominal model of `robot` (the flange itself: no hook)."""
    q_rad = np.radians(np.atleast_2d(np.asarray(joints_deg, float)))
    frames = JointChain(q_rad).frames(Geometry.nominal(robot))
    rotation_6 = frames.flange_columns.transpose(2, 1, 0)  # (N, component, column)
    quat = matrix_to_quaternion(rotation_6 @ rz(robot.tool0_rz_rad))
    return frames.position_mm.T, quat, confdata(robot, q_rad)[:, 3]
