r"""The robot as a URDF: the nominal chain of a robot file, or a calibration's geometry.

Every DH link of the station's model (`station.model.kinematics`) is

    T_i = Rz(q_i) K_i,   K_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i) Ry(beta_i),

so a revolute URDF joint_i about its own z axis, whose fixed origin is the previous link's
constant factor K_{i-1} (joint_1: the base), carries the calibrated geometry exactly: link_i
is the DH frame i-1 turned by q_i. The URDF frame names follow the ROS-Industrial support
packages (e.g. ros-industrial/abb_experimental, abb_irb2600_support): base_link (the robot's
base, ABB's base frame, with a fixed `base`), joint_1..joint_6, link_1..link_6, `flange`
(x out of the flange) and `tool0` = flange * Ry(90 deg) (z out of the flange, ABB's tool0):
so flange = DH frame 6 * Rz(tool0_rz) * Ry(-90 deg). Each fixed origin is written as xyz
(m) and roll-pitch-yaw (rad, URDF's fixed-axis X-Y-Z: R = Rz(yaw) Ry(pitch) Rx(roll)),
to 17 significant digits.

What a URDF cannot carry is named in an XML comment and returned (`UrdfDocument.not_carried`):
joint compliance, lost motion, the other term families, a non-parametric correction, and
the cell's own parameters (cable anchor, hook, cable zero).
"""

from __future__ import annotations

from dataclasses import dataclass
from xml.sax.saxutils import escape

import numpy as np

from station.model.calibration import Calibration
from station.model.kinematics import Geometry
from station.robots import Robot

FRAMES = ("base_link", "base", "link_1", "link_2", "link_3", "link_4", "link_5", "link_6",
          "flange", "tool0")
CELL_PARAMETERS = "the cable anchor, hook and cable zero (the cell's, not the robot's)"


@dataclass(frozen=True)
class UrdfDocument:
    """The URDF text and what it does not carry (one phrase each)."""

    text: str
    not_carried: tuple[str, ...]
    digest: str = ""  # the calibration's ("" for the nominal URDF)


def _rx(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _ry(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def _rz(a: float) -> np.ndarray:
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _translate(x: float, y: float, z: float) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = x, y, z
    return m


def link_constants(geometry: Geometry) -> list[np.ndarray]:
    """K_i (4 x 4, mm) of the six links of one geometry (see the module docstring)."""
    return [_rz(float(geometry.theta_offset_rad[i])) @ _translate(0, 0, float(geometry.d_mm[i]))
            @ _translate(float(geometry.a_mm[i]), 0, 0) @ _rx(float(geometry.alpha_rad[i]))
            @ _ry(float(geometry.beta_rad[i])) for i in range(6)]


def rpy(rotation: np.ndarray) -> tuple[float, float, float]:
    """URDF roll, pitch, yaw (rad) of a rotation matrix: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r = rotation
    pitch = float(np.arctan2(-r[2, 0], np.hypot(r[0, 0], r[1, 0])))
    if np.hypot(r[0, 0], r[1, 0]) < 1e-12:  # pitch +-90 deg: only yaw -+ roll is defined
        return float(np.arctan2(-r[1, 2], r[1, 1])), pitch, 0.0
    return float(np.arctan2(r[2, 1], r[2, 2])), pitch, float(np.arctan2(r[1, 0], r[0, 0]))


def _origin(transform_mm: np.ndarray) -> str:
    xyz = " ".join(f"{v / 1000.0:.17g}" for v in transform_mm[:3, 3])
    angles = " ".join(f"{v:.17g}" for v in rpy(transform_mm[:3, :3]))
    return f'<origin xyz="{xyz}" rpy="{angles}"/>'


def flange_from_dh6(robot: Robot) -> np.ndarray:
    """The ROS-Industrial flange frame in DH frame 6: Rz(tool0_rz) Ry(-90 deg)."""
    return _rz(robot.tool0_rz_rad) @ _ry(-np.pi / 2)


def not_carried(calibration: Calibration | None) -> tuple[str, ...]:
    """What the URDF of this calibration (None: nominal) leaves out."""
    if calibration is None:
        return ()
    left = []
    if calibration.terms is not None and calibration.terms.families:
        left.append("term families " + ", ".join(calibration.terms.families)
                    + " (joint compliance, lost motion, the sensor's scale and exit point: "
                      "pose- or cable-dependent, not geometry)")
    if calibration.correction is not None:
        left.append("the non-parametric correction")
    left.append(CELL_PARAMETERS)
    return tuple(left)


def build_urdf(robot: Robot, calibration: Calibration | None = None) -> UrdfDocument:
    """The URDF of `robot`'s nominal chain, or of the geometry `calibration` identified."""
    digest = ""
    if calibration is None:
        geometry = Geometry.nominal(robot)
        title = f"{robot.model}: nominal kinematics of the robot file {robot.key}.toml"
    else:
        geometry = calibration.layout.geometry(calibration.values)
        digest = calibration.digest or calibration.to_json()["digest"]  # in memory: computed
        title = (f"{robot.model}: calibrated kinematics, calibration {digest} "
                 f"({calibration.method}, {calibration.model} model, {calibration.n_poses} "
                 f"poses)")
    constants = link_constants(geometry)
    left = not_carried(calibration)
    lines = ['<?xml version="1.0"?>',
             f'<robot name="{robot.key}">',
             f"  <!-- {escape(title)} -->",
             "  <!-- written by `station urdf`; frames as the ROS-Industrial support packages "
             "name them; lengths m, angles rad -->"]
    if left:
        lines.append("  <!-- NOT carried by this URDF (apply them with the station): "
                     + escape("; ".join(left)) + " -->")
    for name in FRAMES:
        lines.append(f'  <link name="{name}"/>')
    lines += _fixed("base_link-base", "base_link", "base", np.eye(4))
    parent = "base_link"
    for i in range(6):
        origin = np.eye(4) if i == 0 else constants[i - 1]
        low, high = np.radians([robot.joint_min_deg[i], robot.joint_max_deg[i]])
        speed = 0.0 if robot.max_speed_deg_s is None else np.radians(robot.max_speed_deg_s[i])
        lines += [f'  <joint name="joint_{i + 1}" type="revolute">',
                  f"    {_origin(origin)}",
                  f'    <parent link="{parent}"/>', f'    <child link="link_{i + 1}"/>',
                  '    <axis xyz="0 0 1"/>',
                  f'    <limit lower="{low:.17g}" upper="{high:.17g}" effort="0" '
                  f'velocity="{speed:.17g}"/>',
                  "  </joint>"]
        parent = f"link_{i + 1}"
    lines += _fixed("joint_6-flange", "link_6", "flange", constants[5] @ flange_from_dh6(robot))
    lines += _fixed("link_6-tool0", "flange", "tool0", _ry(np.pi / 2))
    lines.append("</robot>")
    return UrdfDocument("\n".join(lines) + "\n", left, "" if calibration is None else digest)


def _fixed(name: str, parent: str, child: str, transform_mm: np.ndarray) -> list[str]:
    return [f'  <joint name="{name}" type="fixed">', f"    {_origin(transform_mm)}",
            f'    <parent link="{parent}"/>', f'    <child link="{child}"/>', "  </joint>"]
