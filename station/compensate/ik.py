r"""Closed-form inverse kinematics of the nominal model of an ABB six-axis arm with a
spherical wrist (the family of station/robots/*.toml), and ABB confdata.

The chain (standard DH, as the robot files give it): alpha = -90, 0, -90, 90, -90, 0 deg,
theta offsets 0, -90, 0, 0, 0, 0 deg, a = (a_1, a_2, a_3, 0, 0, 0), d = (d_1, 0, 0, d_4, 0,
d_6): an offset shoulder a_1, the upper arm a_2, the elbow offset a_3 and the forearm d_4,
and a spherical wrist with the flange d_6 beyond it. This is the ortho-parallel basis with
a spherical wrist of Brandstötter, Angerer & Hofbaur (2014), "An analytical solution of the
inverse kinematics problem of industrial serial manipulators with an ortho-parallel basis
and a spherical wrist" (OPW; their c_1 = d_1, a_1 = a_1, c_2 = a_2, c_3 = d_4, a_2 = -a_3,
b = 0, c_4 = d_6), solved here as Pieper (1968) does: the wrist centre W = o_6 - d_6 z_6
depends on q_1..q_3 only.

Arm (q_1..q_3). With rho the signed horizontal distance of W from axis 1 along the arm
(rho = +|W_xy| for q_1 = atan2(W_y, W_x), -|W_xy| for q_1 + 180 deg), the arm plane
coordinates of W relative to axis 2 are u = rho - a_1, v = -(W_z - d_1) (frame 1 has
y pointing down), and

    u = a_2 cos t_2 + L cos(t_2 + psi),   v = a_2 sin t_2 + L sin(t_2 + psi),
    L = sqrt(a_3^2 + d_4^2),  phi = atan2(d_4, a_3),  psi = t_3 + phi,

with t_i = q_i + theta_offset_i. So cos psi = (u^2 + v^2 - a_2^2 - L^2) / (2 a_2 L),
psi = +-acos(.), t_2 = atan2(v, u) - atan2(L sin psi, a_2 + L cos psi). Where the arm is
stretched (cos psi = +-1) the position of W does not depend on psi to first order, so the
acos's loss of digits there costs no accuracy in the flange pose.

Wrist (q_4..q_6). R_36 = R_03^T R_06 = Rz(q_4) Rx(90) Rz(q_5) Rx(-90) Rz(q_6)
= Rz(q_4) Ry(-q_5) Rz(q_6), so with M = R_36 and sigma = sign(q_5):
    q_5 = atan2(sigma sqrt(M_02^2 + M_12^2), M_22),
    q_4 = atan2(-sigma M_12, -sigma M_02),  q_6 = atan2(-sigma M_21, sigma M_20).
At the wrist singularity (q_5 = 0) only q_4 + q_6 is determined; q_4 = 0 is returned.

Configurations (ABB RAPID reference, data type confdata): cf1, cf4, cf6 are the quadrants
floor(q / 90 deg) of axes 1, 4 and 6 (quadrant 0 is 0..90 deg, -1 is -90..0 deg); cfx
(0..7) is 4 * [wrist centre behind axis 1] + 2 * [wrist centre behind the lower arm]
+ [axis 5 negative]. "Behind axis 1" is rho < 0; "behind the lower arm" is psi < 0, the
far side of the elbow singularity where W lies on the line of the lower arm
(q_3 = -phi: -76.95 deg on the IRB 120, -90 deg where a_3 = 0). `inverse_kinematics`
returns all eight configurations, indexed by cfx, with q_1, q_4, q_6 in (-180, 180];
`solve` picks the one a robtarget's confdata names, turning axes 1, 4 and 6 by whole turns
into its quadrants, and axes 2 and 3 by a turn into their limits where only that is
inside. Joint limits are the caller's (`within_limits`).
"""

from __future__ import annotations

import numpy as np

from station.errors import StationError
from station.robots import Robot

QUADRANT_RAD = np.pi / 2
QUADRANT_TOLERANCE_RAD = np.radians(1e-6)  # a joint this close to a quadrant edge is in both
REACH_TOLERANCE = 1e-12  # |cos psi| up to 1 + this is the stretched arm, not out of reach
SINGULAR_WRIST = 1e-12  # |sin q5| below this: the wrist singularity
N_CONFIGURATIONS = 8


# alpha (deg), a4..a6 (mm), d2, d3, d5 (mm), theta offsets 1, 3-6 and 2 (deg)
_STRUCTURE = np.array([-90.0, 0, -90, 90, -90, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, -90])
STRUCTURE_TEXT = ("alpha -90, 0, -90, 90, -90, 0 deg; theta offsets 0, -90, 0, 0, 0, 0 deg; "
                  "a4 = a5 = a6 = d2 = d3 = d5 = 0; a2 > 0")


def check_structure(robot: Robot) -> None:
    """StationError unless the robot's nominal chain is the family solved here (see the
    module docstring): an offset shoulder, a2, a3, d4 and a spherical wrist."""
    # one comparison, as np.allclose(actual, expected) would make it (atol 1e-8, rtol 1e-5):
    # the fakes call this for every EGM message, 250 times a second
    offsets = np.degrees(robot.theta_offset_rad)
    actual = np.concatenate([np.degrees(robot.alpha_rad), robot.a_mm[3:], robot.d_mm[[1, 2, 4]],
                             offsets[[0, 2, 3, 4, 5]], offsets[[1]]])
    ok = bool(np.all(np.abs(actual - _STRUCTURE) <= 1e-8 + 1e-5 * np.abs(_STRUCTURE))
              and robot.a_mm[1] > 0)
    if not ok:
        raise StationError(
            f"{robot.model}: the closed-form inverse kinematics solves ABB arms with an "
            f"offset shoulder and a spherical wrist ({STRUCTURE_TEXT}), not this chain"
        )


def _rot_z(theta: np.ndarray) -> np.ndarray:
    c, s = np.cos(theta), np.sin(theta)
    m = np.zeros((*np.shape(theta), 3, 3))
    m[..., 0, 0], m[..., 0, 1], m[..., 1, 0], m[..., 1, 1], m[..., 2, 2] = c, -s, s, c, 1.0
    return m


def _rot_x(alpha: float) -> np.ndarray:
    c, s = np.cos(alpha), np.sin(alpha)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Angles into (-pi, pi]."""
    return np.pi - np.mod(np.pi - angle, 2 * np.pi)


def inverse_kinematics(
    robot: Robot, rotation: np.ndarray, position_mm: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """All eight joint solutions (N, 8, 6) rad, indexed by cfx, for flange (DH frame 6)
    poses: rotation (N, 3, 3), position (N, 3) mm. Also (N, 8) bool: reachable (the arm;
    joint limits are not applied here)."""
    check_structure(robot)
    r06 = np.asarray(rotation, float).reshape(-1, 3, 3)
    p = np.asarray(position_mm, float).reshape(-1, 3)
    n = p.shape[0]
    a1, a2, a3 = robot.a_mm[:3]
    d1, d4, d6 = robot.d_mm[0], robot.d_mm[3], robot.d_mm[5]
    length = np.hypot(a3, d4)
    phi = np.arctan2(d4, a3)
    wrist = p - d6 * r06[:, :, 2]

    front_q1 = np.arctan2(wrist[:, 1], wrist[:, 0])
    radial = np.hypot(wrist[:, 0], wrist[:, 1])
    solutions = np.empty((n, N_CONFIGURATIONS, 6))
    valid = np.ones((n, N_CONFIGURATIONS), bool)
    v = -(wrist[:, 2] - d1)
    for shoulder in (0, 1):
        q1 = front_q1 if shoulder == 0 else _wrap(front_q1 + np.pi)
        u = (radial if shoulder == 0 else -radial) - a1
        cos_psi = (u**2 + v**2 - a2**2 - length**2) / (2 * a2 * length)
        reachable = np.abs(cos_psi) <= 1 + REACH_TOLERANCE
        base_psi = np.arccos(np.clip(cos_psi, -1.0, 1.0))
        for elbow in (0, 1):
            psi = base_psi if elbow == 0 else -base_psi
            t2 = np.arctan2(v, u) - np.arctan2(length * np.sin(psi), a2 + length * np.cos(psi))
            t3 = psi - phi
            q = np.stack([q1, _wrap(t2 - robot.theta_offset_rad[1]), _wrap(t3)], axis=-1)
            r03 = (
                _rot_z(q[:, 0]) @ _rot_x(robot.alpha_rad[0])
                @ _rot_z(t2) @ _rot_x(robot.alpha_rad[1])
                @ _rot_z(t3) @ _rot_x(robot.alpha_rad[2])
            )
            m = np.swapaxes(r03, -1, -2) @ r06
            sin5 = np.hypot(m[:, 0, 2], m[:, 1, 2])
            singular = sin5 < SINGULAR_WRIST
            for wrist_flip in (0, 1):
                sigma = 1.0 if wrist_flip == 0 else -1.0
                q5 = np.arctan2(sigma * sin5, m[:, 2, 2])
                q4 = np.where(singular, 0.0, np.arctan2(-sigma * m[:, 1, 2], -sigma * m[:, 0, 2]))
                q6 = np.where(
                    singular,
                    np.arctan2(m[:, 1, 0], m[:, 0, 0]),
                    np.arctan2(-sigma * m[:, 2, 1], sigma * m[:, 2, 0]),
                )
                index = 4 * shoulder + 2 * elbow + wrist_flip
                solutions[:, index, :3] = q
                solutions[:, index, 3], solutions[:, index, 4] = q4, q5
                solutions[:, index, 5] = q6
                valid[:, index] = reachable
    return solutions, valid


def confdata(robot: Robot, joints_rad: np.ndarray) -> np.ndarray:
    """ABB confdata [cf1, cf4, cf6, cfx] (N, 4) int of joint positions (N, 6) rad."""
    check_structure(robot)
    q = np.atleast_2d(np.asarray(joints_rad, float))
    a1, a2, a3 = robot.a_mm[:3]
    d4 = robot.d_mm[3]
    t2 = q[:, 1] + robot.theta_offset_rad[1]
    t23 = t2 + q[:, 2]
    rho = a1 + a2 * np.cos(t2) + a3 * np.cos(t23) - d4 * np.sin(t23)
    psi = q[:, 2] + np.arctan2(d4, a3)
    cfx = 4 * (rho < 0) + 2 * (_wrap(psi) < 0) + (q[:, 4] < 0)
    quadrants = np.floor(q[:, [0, 3, 5]] / QUADRANT_RAD).astype(int)
    return np.column_stack([quadrants, cfx]).astype(int)


def within_limits(robot: Robot, joints_rad: np.ndarray, margin_deg: float = 0.0) -> np.ndarray:
    """(N,) bool: every joint inside the robot file's limits, `margin_deg` inside them."""
    q = np.degrees(np.atleast_2d(np.asarray(joints_rad, float)))
    return np.all((q >= robot.joint_min_deg + margin_deg)
                  & (q <= robot.joint_max_deg - margin_deg), axis=-1)


def _into_quadrant(angle: np.ndarray, quadrant: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """angle + 2 pi k inside quadrant [90 cf, 90 (cf + 1)) deg (with a small tolerance at
    the edges), and whether there is such a k."""
    low = quadrant * QUADRANT_RAD - QUADRANT_TOLERANCE_RAD
    turned = low + np.mod(angle - low, 2 * np.pi)
    return turned, turned < (quadrant + 1) * QUADRANT_RAD + QUADRANT_TOLERANCE_RAD


def solve(
    robot: Robot, rotation: np.ndarray, position_mm: np.ndarray, conf: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Joints (N, 6) rad for flange poses and their confdata (N, 4), and (N,) bool: a
    solution with that configuration exists (reachable, quadrants consistent). Joint
    limits are not applied here."""
    conf = np.atleast_2d(np.asarray(conf, int))
    solutions, valid = inverse_kinematics(robot, rotation, position_mm)
    rows = np.arange(solutions.shape[0])
    cfx = np.clip(conf[:, 3], 0, N_CONFIGURATIONS - 1)
    joints = solutions[rows, cfx].copy()
    ok = valid[rows, cfx] & (conf[:, 3] >= 0) & (conf[:, 3] < N_CONFIGURATIONS)
    for column, axis in ((0, 0), (1, 3), (2, 5)):
        joints[:, axis], inside = _into_quadrant(joints[:, axis], conf[:, column])
        ok &= inside
    for axis in (1, 2):  # no quadrant in confdata: the turn the joint limits allow
        joints[:, axis] = _into_limits(robot, axis, joints[:, axis])
    return joints, ok


def _into_limits(robot: Robot, axis: int, angle: np.ndarray) -> np.ndarray:
    """angle, or angle -+ 2 pi where that is inside the axis' limits and angle is not
    (axis 3 of the IRB 1200 and 1600 turns beyond -180 deg)."""
    low, high = np.radians(robot.joint_min_deg[axis]), np.radians(robot.joint_max_deg[axis])
    for turn in (-2 * np.pi, 2 * np.pi):
        moved = angle + turn
        angle = np.where(((angle < low) | (angle > high)) & (moved >= low) & (moved <= high),
                         moved, angle)
    return angle
