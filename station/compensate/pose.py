r"""Full-pose forward kinematics (TCP position and flange orientation) and its joint Jacobian.

`station.model.kinematics.JointChain.frames` already carries everything: the flange rotation
R_6, the frame origins o_0..o_6 and joint axes z_0..z_5, and the tool point
p = o_6 + R_6 h for the geometry's hook h. For joint j (0-based) turning about z_j
through o_j, the geometric Jacobian of the TCP is

    dp/dq_j = z_j x (p - o_j),      d(omega)/dq_j = z_j,

with omega the rotation vector in the base frame (Siciliano et al., "Robotics: Modelling,
Planning and Control", 2009, sec. 3.1). Everything is vectorised over N poses.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from station.model.kinematics import Geometry, JointChain


@dataclass(frozen=True)
class Pose:
    """N TCP poses in the base frame: position (N, 3) mm and flange rotation (N, 3, 3)."""

    position_mm: np.ndarray
    rotation: np.ndarray


def with_tool(geometry: Geometry, tcp_dh_mm: np.ndarray) -> Geometry:
    """The geometry with its tool point (hook) replaced by a TCP in DH frame 6."""
    return replace(geometry, hook_mm=np.asarray(tcp_dh_mm, float))


def forward_pose(q_rad: np.ndarray, geometry: Geometry) -> Pose:
    """TCP position and flange rotation for joints (N, 6) rad; the TCP is geometry.hook_mm."""
    frames = JointChain(q_rad).frames(geometry)
    return Pose(frames.position_mm.T.copy(), frames.flange_columns.transpose(2, 1, 0).copy())


def forward_pose_and_jacobian(q_rad: np.ndarray, geometry: Geometry) -> tuple[Pose, np.ndarray]:
    """`forward_pose` and the (N, 6, 6) Jacobian: rows dp (mm/rad) then d(omega) (rad/rad)."""
    frames = JointChain(q_rad).frames(geometry)
    p = frames.position_mm  # (3, N)
    axes = frames.z_before  # (6, 3, N): z_j
    lever = p[None] - frames.origins[:6]  # (6, 3, N): p - o_j
    linear = np.stack(
        [
            axes[:, 1] * lever[:, 2] - axes[:, 2] * lever[:, 1],
            axes[:, 2] * lever[:, 0] - axes[:, 0] * lever[:, 2],
            axes[:, 0] * lever[:, 1] - axes[:, 1] * lever[:, 0],
        ],
        axis=1,
    )  # (6 joints, 3, N)
    jacobian = np.concatenate([linear, axes], axis=1).transpose(2, 1, 0)  # (N, 6 rows, 6 joints)
    pose = Pose(p.T.copy(), frames.flange_columns.transpose(2, 1, 0).copy())
    return pose, jacobian
