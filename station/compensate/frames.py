r"""Rotations, quaternions and the tool (TCP) in the flange frame, as RAPID writes them.

RAPID's `orient` is a unit quaternion [q1, q2, q3, q4] = [w, x, y, z] (scalar first);
scipy's `Rotation` is scalar last, so the conversions here reorder. A quaternion and its
negative are the same rotation; `matrix_to_quaternion` returns the one with w >= 0 (the
form RobotStudio shows).

The controller's flange frame tool0 is DH frame 6 turned about z by the robot's
`tool0_rz_rad` (the IRB 120: 180 deg). Tool data (`--tool X,Y,Z[,QW,QX,QY,QZ]`) are in
tool0, as in RAPID tooldata; the calibration's hook is in DH frame 6 (the kinematic
model's). `Tool` holds both forms:

    T_tcp = T_dh6 [R_dh, p_dh; 0, 1],  p_dh = Rz(rz) p_tool0,  R_dh = Rz(rz) R_tool0.

The orientation error of a pose R against a target R* is the rotation vector of R R*^T;
`rotation_error` returns its exact angle via atan2(|sin|, cos) so that angles of 1e-10 rad
are resolved (arccos of the trace is not).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from station.errors import StationError


def rz(angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def quaternion_to_matrix(wxyz: np.ndarray) -> np.ndarray:
    """(..., 4) unit quaternions [w, x, y, z] -> (..., 3, 3) rotation matrices."""
    q = np.asarray(wxyz, float)
    flat = q.reshape(-1, 4)
    matrices = Rotation.from_quat(flat[:, [1, 2, 3, 0]]).as_matrix()
    return matrices.reshape(*q.shape[:-1], 3, 3)


def matrix_to_quaternion(matrices: np.ndarray) -> np.ndarray:
    """(..., 3, 3) rotation matrices -> (..., 4) unit quaternions [w, x, y, z], w >= 0."""
    m = np.asarray(matrices, float)
    xyzw = Rotation.from_matrix(m.reshape(-1, 3, 3)).as_quat()
    wxyz = xyzw[:, [3, 0, 1, 2]]
    wxyz *= np.where(wxyz[:, :1] < 0, -1.0, 1.0)
    return wxyz.reshape(*m.shape[:-2], 4)


def skew_vector(m: np.ndarray) -> np.ndarray:
    """vee((M - M^T) / 2) of (..., 3, 3): the rotation vector of M to first order."""
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
        axis=-1,
    )


def rotation_error(r: np.ndarray, r_target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """First-order error vector (..., 3) of r against r_target (base frame, rad) and the
    exact angle (...,) of r r_target^T, rad."""
    m = r @ np.swapaxes(r_target, -1, -2)
    vector = skew_vector(m)
    cosine = 0.5 * (np.trace(m, axis1=-2, axis2=-1) - 1.0)
    return vector, np.arctan2(np.linalg.norm(vector, axis=-1), cosine)


@dataclass(frozen=True)
class Tool:
    """A TCP in the flange frame: position (mm) and orientation in tool0, as RAPID tooldata."""

    position_mm: np.ndarray  # (3,) in tool0
    quaternion: np.ndarray  # (4,) w, x, y, z: the TCP frame's orientation in tool0
    source: str = "flange"  # "flange", "hook" (the calibration's) or "given"

    @classmethod
    def flange(cls) -> Tool:
        return cls(np.zeros(3), np.array([1.0, 0.0, 0.0, 0.0]), "flange")

    @classmethod
    def from_dh(cls, position_dh_mm: np.ndarray, tool0_rz_rad: float, source: str) -> Tool:
        """A TCP given in DH frame 6 (the calibration's hook), orientation that of tool0."""
        back = rz(-tool0_rz_rad)
        return cls(back @ np.asarray(position_dh_mm, float), np.array([1.0, 0, 0, 0]), source)

    def position_dh_mm(self, tool0_rz_rad: float) -> np.ndarray:
        return rz(tool0_rz_rad) @ self.position_mm

    def rotation_dh(self, tool0_rz_rad: float) -> np.ndarray:
        """Orientation of the TCP frame in DH frame 6."""
        return rz(tool0_rz_rad) @ quaternion_to_matrix(self.quaternion)

    def rapid(self) -> str:
        """The tframe part of RAPID tooldata: [[x,y,z],[q1,q2,q3,q4]]."""
        p = ",".join(f"{v:.4f}" for v in self.position_mm)
        q = ",".join(f"{v:.8f}" for v in self.quaternion)
        return f"[[{p}],[{q}]]"


def normalised_quaternion(wxyz: np.ndarray, where: str) -> np.ndarray:
    """A unit quaternion from a given one: StationError if its norm is 0 or far from 1
    (a rounded quaternion, |norm - 1| <= 0.01, is normalised)."""
    q = np.asarray(wxyz, float)
    norm = float(np.linalg.norm(q))
    if not np.isfinite(norm) or norm < 1e-9:
        raise StationError(f"{where}: quaternion [{', '.join(f'{v:g}' for v in q)}] has norm 0")
    if abs(norm - 1.0) > 0.01:
        raise StationError(
            f"{where}: quaternion [{', '.join(f'{v:g}' for v in q)}] is not a unit quaternion "
            f"(norm {norm:.4g})"
        )
    return q / norm


def parse_tool(text: str | None, hook_dh_mm: np.ndarray, tool0_rz_rad: float,
               reach_mm: float | None = None) -> Tool:
    """`--tool`: None or "flange" (tool0), "hook" (the calibration's hook), or
    "X,Y,Z[,QW,QX,QY,QZ]" in tool0 (mm, unit quaternion). A TCP farther from the flange
    than `reach_mm` (the robot's reach, `Robot.reach_mm`) is refused: no tool is longer
    than the arm that carries it."""
    if text is None or text.strip().lower() in ("", "flange", "tool0"):
        return Tool.flange()
    if text.strip().lower() == "hook":
        return Tool.from_dh(hook_dh_mm, tool0_rz_rad, "hook")
    try:
        values = [float(v) for v in text.split(",")]
    except ValueError:
        raise StationError(
            f"--tool {text!r}: expected X,Y,Z[,QW,QX,QY,QZ] (mm, quaternion), 'hook' or 'flange'"
        ) from None
    if len(values) not in (3, 7) or not np.all(np.isfinite(values)):
        raise StationError(
            f"--tool {text!r}: expected 3 or 7 finite numbers X,Y,Z[,QW,QX,QY,QZ]"
        )
    offset_mm = float(np.linalg.norm(values[:3]))
    if reach_mm is not None and offset_mm > reach_mm:
        raise StationError(
            f"--tool {text!r}: the TCP is {offset_mm:.6g} mm from the flange, beyond the "
            f"robot's reach ({reach_mm:.0f} mm); give X,Y,Z in mm")
    quaternion = np.array([1.0, 0.0, 0.0, 0.0]) if len(values) == 3 else normalised_quaternion(
        np.array(values[3:]), "--tool"
    )
    return Tool(np.array(values[:3]), quaternion, "given")
