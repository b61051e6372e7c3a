"""The virtual cell's hidden truth: the robot's real kinematics, anchor, hook and cable zero.

A `CellTruth` is the full 31-entry parameter vector of `station.model.parameters` with seeded
random deviations from nominal of the size a real IRB 120 has (lengths 0.1-0.5 mm,
angles 0.01-0.05 deg, random sign), a cable anchor a few mm from where the cell
configuration says it is, and a hook a fraction of a mm off its drawing position.

What the devices report is derived from it (`station.sim.cell` adds time, noise and
rounding):
  - true cable length   L = |FK(q; theta_true) - P0_true| + l0_true, or with the
    non-geometric errors of the cell's [errors] (`errors`, `station.sim.errors`) the
    link angles q + dq (compliance, lost motion), a scatter at the hook and the sensor's
    own reading, L = (1 + s) |p - E(u)| + l0_true
  - controller flange   x_ctrl = FK(q; theta_nominal, hook = 0)   (its nominal model,
    computed from the unrounded joint angles, as a controller does)

Tests read the truth through `VirtualCell.truth`; it is never written to a session.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from station.model.kinematics import Geometry, forward_position_mm
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout
from station.robots import Robot, load_robot
from station.sim.errors import RealErrors
from station.sim.tool0 import tool0_pose

# Sizes of the hidden deviations (uniform magnitude in [low, high], random sign).
LENGTH_DEVIATION_MM = (0.1, 0.5)
ANGLE_DEVIATION_DEG = (0.01, 0.05)
ANCHOR_DEVIATION_MM = 3.0  # std per axis: the anchor is measured roughly with a tape
HOOK_DEVIATION_MM = 0.5  # uniform +-: the hook is machined, its position on the drawing
CABLE_ZERO_DEVIATION_MM = 1.0  # std


@dataclass(frozen=True)
class CellTruth:
    """The true parameter vector of a cell and the nominal one it deviates from."""

    layout: ParameterLayout
    values: np.ndarray  # (31,) true parameters, internal units (mm, rad)
    nominal_values: np.ndarray  # (31,) zeros for kinematics, configured anchor/hook/l0
    seed: int = 0
    errors: RealErrors | None = None  # the non-geometric errors (None: a geometric robot)
    _nominal_geometry: Geometry = field(init=False, repr=False, compare=False)
    _true_geometry: Geometry = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_nominal_geometry", Geometry.nominal(self.layout.robot))
        object.__setattr__(self, "_true_geometry", self.layout.geometry(self.values))

    @property
    def robot(self) -> Robot:
        return self.layout.robot

    @property
    def anchor_mm(self) -> np.ndarray:
        return self.values[ANCHOR].copy()

    @property
    def hook_mm(self) -> np.ndarray:
        return self.values[HOOK].copy()

    @property
    def cable_zero_mm(self) -> float:
        return float(self.values[CABLE_ZERO])

    def hook_position_mm(self, joints_deg: np.ndarray, approach: np.ndarray | None = None,
                         scatter_mm: np.ndarray | None = None,
                         rates_deg: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """True hook positions (N, 3) in the base frame for the joint angles (N, 6) the
        motors hold; with errors, at the link angles they bend and lag to (approach: the
        sign of each joint's last motion, default +1, from below) plus `scatter_mm` (3,).
        rates_deg (joint speeds deg/s, accelerations deg/s^2, (N, 6) each): a moving arm,
        bent by its inertia too."""
        q = np.radians(np.atleast_2d(np.asarray(joints_deg, float)))
        if self.errors is None:
            return forward_position_mm(q, self._true_geometry)
        rigid = forward_position_mm(q, self._true_geometry)
        anchor = self.values[ANCHOR]
        length = np.linalg.norm(rigid - anchor, axis=1) + self.values[CABLE_ZERO]
        rates = None if rates_deg is None else tuple(np.radians(r) for r in rates_deg)
        offsets = self.errors.joint_offsets_rad(q, self._true_geometry, self.values[HOOK],
                                                anchor, length, approach, rates)
        p = forward_position_mm(q + offsets, self._true_geometry)
        return p if scatter_mm is None else p + scatter_mm

    def length_mm(self, joints_deg: np.ndarray, approach: np.ndarray | None = None,
                  scatter_mm: np.ndarray | None = None,
                  rates_deg: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """True cable lengths (N,) as the indicator would show them without noise."""
        p = self.hook_position_mm(joints_deg, approach, scatter_mm, rates_deg)
        if self.errors is not None:
            return self.errors.reading_mm(p, self.values[ANCHOR], float(self.values[CABLE_ZERO]))
        return np.linalg.norm(p - self.values[ANCHOR], axis=1) + self.values[CABLE_ZERO]

    def controller_flange_mm(self, joints_deg: np.ndarray) -> np.ndarray:
        """Flange positions (N, 3) the controller computes with its nominal model."""
        q = np.radians(np.atleast_2d(joints_deg))
        return forward_position_mm(q, self._nominal_geometry)

    def controller_tool0(self, joints_deg: np.ndarray) -> tuple[np.ndarray, np.ndarray,
                                                                np.ndarray]:
        """(flange_mm (N, 3), unit quaternion (N, 4), cfx (N,)) from the nominal model."""
        return tool0_pose(joints_deg, self.robot)

    def deviations_display(self) -> dict[str, float]:
        """Name -> true value minus nominal, display units (mm, deg): for test messages."""
        scale = self.layout.display_scale
        delta = (self.values - self.nominal_values) * scale
        return {name: float(v) for name, v in zip(self.layout.names, delta, strict=True)}


def _signed_uniform(rng: np.random.Generator, low: float, high: float, n: int) -> np.ndarray:
    return rng.uniform(low, high, n) * rng.choice([-1.0, 1.0], n)


def make_truth(
    seed: int,
    anchor_mm: np.ndarray,
    hook_mm: np.ndarray,
    cable_zero_mm: float = 0.0,
    robot: str | Robot = "irb120",
    errors: RealErrors | None = None,
) -> CellTruth:
    """A seeded random cell around the configured (nominal) anchor, hook and cable zero,
    with the non-geometric `errors` (`station.sim.errors.draw_errors`) if given."""
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    layout = ParameterLayout.for_robot(robot)
    rng = np.random.default_rng(seed)
    nominal = np.zeros(N_PARAMETERS)
    nominal[ANCHOR] = np.asarray(anchor_mm, float)
    nominal[HOOK] = np.asarray(hook_mm, float)
    nominal[CABLE_ZERO] = float(cable_zero_mm)
    values = nominal.copy()
    is_angle = np.array(layout.units[:24]) == "deg"
    lengths = _signed_uniform(rng, *LENGTH_DEVIATION_MM, 24)
    angles = np.radians(_signed_uniform(rng, *ANGLE_DEVIATION_DEG, 24))
    values[:24] = np.where(is_angle, angles, lengths)
    values[ANCHOR] += rng.normal(0.0, ANCHOR_DEVIATION_MM, 3)
    values[HOOK] += rng.uniform(-HOOK_DEVIATION_MM, HOOK_DEVIATION_MM, 3)
    values[CABLE_ZERO] += rng.normal(0.0, CABLE_ZERO_DEVIATION_MM)
    return CellTruth(layout=layout, values=values, nominal_values=nominal, seed=seed,
                     errors=errors)
