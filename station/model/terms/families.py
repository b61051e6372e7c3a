r"""The non-geometric term families: what each adds to the cable model, and its prior.

Each family is a physical effect with a few constant parameters t, appended to the 31
geometric ones (`station.parameters`). Two kinds:

joint families move the link angles the kinematics sees, q_link = q + B(q) t, with a
basis B (N, 6, k) fixed per pose (computed once from the data):

- `compliance`: dq_j = c_j tau_j(q), j = 2, 3, 5, with tau_j the static torque of
  joint j (`statics.joint_torques_nm`: the links' weights from the robot file's
  [masses], the payload on the flange and the cable's pull, from the cell's [geometry])
  and c_j = 1 / k_j the joint's compliance (Dumas et al., Robotica 2011). Prior: mean 0,
  sigma 1 / k_typ (the robot file's [stiffness]). Joints 1, 4 and 6 carry only the
  cable's pull (tau ~ 1 N m, a few um at the hook) and are left out.
- `backlash`: dq_j = -b_j s_j / 2, s_j = +-1 the direction joint j last moved in
  towards the pose (lost motion b_j: the link lags the motor). With a plan that
  approaches every pose from below (`[collect] approach_deg`), s = +1 everywhere and b_j
  trades exactly with the joint zero theta_j: the family is then not identifiable (the
  comparison says so). Prior: mean 0, sigma LOST_MOTION_SIGMA_DEG.

length families change what the sensor reads for a hook position p, with
d = |p - P0| and u = (p - P0) / d:

- `scale`: L = (1 + s) d + ...: the sensor's scale error s (ppm). Prior sigma
  SCALE_SIGMA_PPM. With one cable it trades with the size of the whole robot (every
  length and the anchor scaled together), so only its prior separates the two.
- `exit`: the cable's exit point moving on its guide with the cable's direction, to
  first order E = P0 + G u, so L = ... - u^T S u with S the symmetric part of G; its
  trace only shifts the cable zero (u.u = 1), so 5 parameters: S = [[xx, xy, xz], [xy,
  yy, yz], [xz, yz, -xx - yy]]. Prior sigma EXIT_SIGMA_MM each.

Whole model: L = (1 + s) |p(q + B t) - P0| - u^T S u + l0 (`model.TermModel`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass

import numpy as np

from station.errors import StationError
from station.model.choices import FAMILY_ORDER, Approach, FamilyName
from station.model.kinematics import Geometry
from station.model.terms.statics import Loads, joint_torques_nm, load_accelerations_m_s2
from station.robots import Robot

COMPLIANCE_JOINTS = (1, 2, 4)  # 0-based: joints 2, 3 and 5
LOST_MOTION_SIGMA_DEG = 0.02  # ~1 arcmin: the lost motion of small arms' gears
SCALE_SIGMA_PPM = 100.0  # 0.01 %: a drawstring's scale after its own calibration
EXIT_SIGMA_MM = 0.5  # an exit eyelet or guide roller of 1-3 mm
APPROACHES = tuple(a.value for a in Approach)


class FamilyKind(enum.StrEnum):
    """What a family acts on: the joint angles, or the cable length."""

    JOINT = "joint"
    LENGTH = "length"


@dataclass(frozen=True)
class Family:
    """One term family: its parameter names, display unit and scale (display = internal x
    scale), what it is, and where its prior comes from."""

    name: FamilyName
    kind: FamilyKind
    parameters: tuple[str, ...]
    unit: str
    display_scale: float
    description: str
    prior_source: str


FAMILIES: dict[FamilyName, Family] = {
    FamilyName.COMPLIANCE: Family(
        FamilyName.COMPLIANCE, FamilyKind.JOINT,
        tuple(f"compliance_q{j + 1}" for j in COMPLIANCE_JOINTS),
        "urad/Nm", 1e6,
        "joint compliance 1/k of joints 2, 3, 5 under gravity, the payload and the cable's pull",
        "1 / the robot file's [stiffness] typical_nm_per_rad"),
    FamilyName.BACKLASH: Family(
        FamilyName.BACKLASH, FamilyKind.JOINT, tuple(f"lost_motion_q{j + 1}" for j in range(6)),
        "deg",
        float(np.degrees(1.0)),
        "lost motion of each joint against the direction it approached the pose from",
        f"{LOST_MOTION_SIGMA_DEG:g} deg: about 1 arcmin, the lost motion of small arms' gears"),
    FamilyName.SCALE: Family(
        FamilyName.SCALE, FamilyKind.LENGTH, ("sensor_scale",), "ppm", 1e6,
        "the cable sensor's scale error",
        f"{SCALE_SIGMA_PPM:g} ppm: a drawstring sensor after its own calibration"),
    FamilyName.EXIT: Family(
        FamilyName.EXIT, FamilyKind.LENGTH,
        ("exit_xx", "exit_yy", "exit_xy", "exit_xz", "exit_yz"), "mm", 1.0,
        "the cable's exit point moving on its guide with the cable's direction",
        f"{EXIT_SIGMA_MM:g} mm: the size of an exit eyelet or guide roller"),
}


def parse_terms(text: str) -> str | tuple[str, ...]:
    """`--terms auto|none|LIST` -> "auto" or the families (canonical order; none: ())."""
    value = (text or "").strip().lower()
    if value == "auto":
        return "auto"
    if value in ("none", ""):
        return ()
    names = [name.strip() for name in value.split(",") if name.strip()]
    unknown = [name for name in names if name not in FAMILIES]
    if unknown:
        raise StationError(f"--terms: unknown term family {unknown[0]!r} (choose auto, none, or "
                           f"a list of {', '.join(FAMILY_ORDER)})")
    return tuple(name for name in FAMILY_ORDER if name in names)


def family_prior_sigma(name: str, robot: Robot) -> np.ndarray:
    """The prior 1-sigma of a family's parameters, internal units."""
    if name not in FAMILIES:
        raise StationError(f"unknown term family {name!r}")
    family = FamilyName(name)
    if family is FamilyName.COMPLIANCE:
        if robot.stiffness_nm_per_rad is None:
            raise StationError(f"--terms compliance: robot {robot.key!r} has no [stiffness]")
        return 1.0 / robot.stiffness_nm_per_rad[list(COMPLIANCE_JOINTS)]
    if family is FamilyName.BACKLASH:
        return np.full(6, np.radians(LOST_MOTION_SIGMA_DEG))
    if family is FamilyName.SCALE:
        return np.array([SCALE_SIGMA_PPM * 1e-6])
    return np.full(5, EXIT_SIGMA_MM)


def unavailable(name: str, robot: Robot, loads: Loads) -> str:
    """Why a family cannot be used with this robot and these loads ("" if it can)."""
    if FamilyName(name) is FamilyName.COMPLIANCE:
        if robot.masses is None or robot.stiffness_nm_per_rad is None:
            return f"robot {robot.key!r} has no [masses] and [stiffness]"
        if not loads.any:
            return "no loads known"
    return ""


def compliance_basis(q_rad: np.ndarray, length_mm: np.ndarray, robot: Robot, loads: Loads,
                     hook_mm: np.ndarray, anchor_mm: np.ndarray,
                     rates_rad: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """(N, 6, 3): tau_j on the diagonal of the compliance joints (nominal kinematics);
    rates_rad (qd rad/s, qdd rad/s^2, (N, 6) each): poses read in motion, the arm's
    inertia in the torques too (`statics.load_accelerations_m_s2`)."""
    nominal = Geometry.nominal(robot)
    accel = None if rates_rad is None else load_accelerations_m_s2(
        q_rad, rates_rad[0], rates_rad[1], nominal, loads)
    tau = joint_torques_nm(q_rad, nominal, loads, hook_mm, anchor_mm, length_mm, accel)
    basis = np.zeros((tau.shape[0], 6, len(COMPLIANCE_JOINTS)))
    for k, j in enumerate(COMPLIANCE_JOINTS):
        basis[:, j, k] = tau[:, j]
    return basis


def backlash_basis(approach: np.ndarray) -> np.ndarray:
    """(N, 6, 6): -s_j / 2 on the diagonal, s (N, 6) the approach signs."""
    signs = np.asarray(approach, float)
    basis = np.zeros((signs.shape[0], 6, 6))
    index = np.arange(6)
    basis[:, index, index] = -0.5 * signs
    return basis


def approach_signs(joints_deg: np.ndarray, approach: str) -> np.ndarray:
    """(N, 6) the direction each joint last moved in towards each pose: +1 everywhere for
    a fixed approach from below; in row order, the sign of q_k - q_{k-1} (a joint that
    did not move keeps its last sign; the first pose: +1)."""
    joints = np.atleast_2d(np.asarray(joints_deg, float))
    if approach not in APPROACHES:
        raise ValueError(f"approach must be one of {APPROACHES}, got {approach!r}")
    if Approach(approach) is Approach.FIXED:
        return np.ones_like(joints)
    signs = np.ones_like(joints)
    for k in range(1, joints.shape[0]):
        delta = joints[k] - joints[k - 1]
        signs[k] = np.where(np.abs(delta) > 1e-9, np.sign(delta), signs[k - 1])
    return signs


def exit_basis(u: np.ndarray) -> np.ndarray:
    """(5, N): u^T M_k u for the traceless symmetric basis of S (module docstring),
    u (3, N) unit directions."""
    x, y, z = u
    return np.stack([x * x - z * z, y * y - z * z, 2 * x * y, 2 * x * z, 2 * y * z])


def exit_matrix(t: np.ndarray) -> np.ndarray:
    """S (3, 3) from its 5 parameters [xx, yy, xy, xz, yz]."""
    xx, yy, xy, xz, yz = np.asarray(t, float)
    return np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, -xx - yy]])


def sensor_reading_mm(offset_mm: np.ndarray, scale: float, exit_t: np.ndarray | None,
                      cable_zero_mm: float) -> np.ndarray:
    """L = (1 + s) d - u^T S u + l0 for hook-minus-anchor offsets (N, 3): what the sensor
    reads with the length families (`scale`, `exit`; exit_t None: no exit term)."""
    offset = np.atleast_2d(np.asarray(offset_mm, float))
    d = np.linalg.norm(offset, axis=1)
    length = (1.0 + scale) * d + cable_zero_mm
    if exit_t is not None:
        u = offset / d[:, None]
        length -= np.einsum("nk,kl,nl->n", u, exit_matrix(exit_t), u)
    return length
