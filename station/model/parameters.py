"""The calibration parameter vector: names, units, and how it maps to a `Geometry`.

Full vector (31 entries for a 6-axis robot), in this order:
  per link i = 1..6: a_i, d_i (or beta_i on Hayati links), alpha_i, theta_i   (24)
  anchor_x, anchor_y, anchor_z   cable anchor P0 in the base frame           (3)
  hook_x, hook_y, hook_z         cable hook on the flange, flange frame       (3)
  cable_zero                     cable length zero offset l0                  (1)

Values are held in internal units (mm, rad). Kinematic entries are *deviations* from the
robot's nominal DH values; anchor, hook and cable zero are absolute. Display units are mm
and deg (`to_display`).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from station.model.kinematics import Geometry
from station.robots import Robot

N_LINK_SLOTS = 4
ANCHOR = slice(24, 27)
HOOK = slice(27, 30)
CABLE_ZERO = 30
N_PARAMETERS = 31


@dataclass(frozen=True)
class ParameterLayout:
    """Names, display units and nominal values of the full parameter vector for a robot."""

    robot: Robot
    names: tuple[str, ...]
    units: tuple[str, ...]  # display units: "mm" or "deg"
    nominal_dh: (
        np.ndarray
    )  # (31,) nominal DH value of each kinematic entry (internal units), 0 elsewhere

    @classmethod
    def for_robot(cls, robot: Robot) -> ParameterLayout:
        names: list[str] = []
        units: list[str] = []
        nominal = np.zeros(N_PARAMETERS)
        for i in range(6):
            second = "beta" if i in robot.hayati_links else "d"
            names += [f"a{i + 1}", f"{second}{i + 1}", f"alpha{i + 1}", f"theta{i + 1}"]
            units += ["mm", "mm" if second == "d" else "deg", "deg", "deg"]
            nominal[4 * i : 4 * i + 4] = [
                robot.a_mm[i],
                robot.d_mm[i] if second == "d" else 0.0,
                robot.alpha_rad[i],
                robot.theta_offset_rad[i],
            ]
        names += ["anchor_x", "anchor_y", "anchor_z", "hook_x", "hook_y", "hook_z", "cable_zero"]
        units += ["mm"] * 7
        return cls(robot, tuple(names), tuple(units), nominal)

    @property
    def display_scale(self) -> np.ndarray:
        """Multiply internal values by this to get display units (rad -> deg)."""
        return np.where(np.array(self.units) == "deg", 180.0 / np.pi, 1.0)

    def geometry(self, values: np.ndarray) -> Geometry:
        """The kinematic geometry for a parameter vector (31,) or a batch (M, 31)."""
        values = np.asarray(values, float)
        link = values[..., :24].reshape(*values.shape[:-1], 6, N_LINK_SLOTS)
        robot = self.robot
        is_beta = self._hayati_mask
        second = link[..., 1]
        return Geometry(
            a_mm=robot.a_mm + link[..., 0],
            d_mm=robot.d_mm + second * (1.0 - is_beta),
            alpha_rad=robot.alpha_rad + link[..., 2],
            theta_offset_rad=robot.theta_offset_rad + link[..., 3],
            beta_rad=second * is_beta,
            hook_mm=values[..., HOOK],
        )

    @cached_property
    def _hayati_mask(self) -> np.ndarray:
        """1.0 on links whose second slot is beta, 0.0 where it is d."""
        mask = np.zeros(6)
        mask[list(self.robot.hayati_links)] = 1.0
        return mask

    def link_jacobian_rows(self) -> np.ndarray:
        """For each of the 24 kinematic entries, its row in the (5 LINK_PARAMETERS, 6 links)
        Jacobian blocks of `directional_jacobian`, flattened as parameter * 6 + link."""
        rows = []
        for i in range(6):
            second = 4 if i in self.robot.hayati_links else 1  # beta or d
            rows += [0 * 6 + i, second * 6 + i, 2 * 6 + i, 3 * 6 + i]
        return np.array(rows)
