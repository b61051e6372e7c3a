r"""The virtual robot's non-geometric errors: what a real arm and a real drawstring add.

Drawn once per cell from its `[errors]` section (`station.config.ErrorsConfig`) and the
seed, beside the geometric deviations of `station.sim.truth`; the controller never sees
them (it reports the motor-side joint angles and its nominal flange position), only the
cable does, through the true hook position and the sensor's own reading:

- Joint compliance: each joint deflects by dq_j = tau_j / k_j under the torque of
  gravity on the links and the payload and of the cable's pull
  (`station.model.terms.statics`), k_j = the robot file's typical stiffness divided
  by `compliance` and spread by a factor in [1 - s, 1 + s] (s `stiffness_spread`); the
  true link masses differ from the robot file's by `link_mass_error` (relative 1-sigma)
  and the spring force from the configured one by `cable_force_error`.
- Lost motion (backlash): the link lags the motor by half the lost motion b_j against
  the direction the joint last moved in, dq_j = +-b_j / 2 (hysteresis: a joint that did
  not move keeps its side). b_j is drawn in [0.5, 1] x `backlash_deg`.
- Thermal growth of the links over the collection (`station.sim.link_drift`: every link
  length grows in proportion, the longest by expansion_per_k x thermal_rise_k x its
  length, along a saturating warm-up).
- The sensor: a scale error s (drawn in [0.5, 1] x `sensor_scale_ppm`, random sign) and
  the cable's exit point moving on its guide with the cable's direction u, to first order
  E = P0 + G u (G a random 3 x 3 matrix, entries N(0, exit_mm^2)), so the reading is

      L = (1 + s) |p - E| + l0.

- Transmission error of strain-wave (harmonic) gears: the link angle runs ahead of and
  behind the motor's by dq_j = A_j sin(2 pi q_j / P + phi_j), periodic in the joint
  angle with the period P of the gear's wave generator referred to the output (360 deg
  over the ratio: 3.6 deg at 100:1), A_j drawn in [0.5, 1] x `transmission_arcmin`
  (Harmonic Drive's CSF/SHF catalogues: transmission accuracy 1 arcmin and below;
  Tuttle & Seering, "A nonlinear model of a harmonic drive gear transmission", IEEE
  T-RA 12, 1996). No term family models it: it is the virtual cell's error the model
  lacks (fixtures/cells/sim-unmodelled.toml).
- Repeatability: every visit of a pose puts the hook off by an isotropic Gaussian
  scatter of sigma = RP / 3.617 per axis, RP the ISO 9283 pose repeatability (the
  l-bar + 3 S_l of a 3D normal scatter is 3.617 sigma).

Every error is zero unless its [errors] key is set (fixtures/cells/sim-real.toml turns
them on at published magnitudes, with its sources).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from station.config.cell import ErrorsConfig
from station.identify.adequacy import RP_PER_SIGMA
from station.model.kinematics import Geometry
from station.model.terms.statics import Loads, joint_torques_nm, load_accelerations_m_s2
from station.robots import LinkMasses, Robot

ERRORS_SEED = 5_150_011


@dataclass(frozen=True)
class RealErrors:
    """One draw of the non-geometric errors (see the module docstring). Internal units."""

    compliance_rad_per_nm: np.ndarray  # (6,) 1 / k_j; 0: a stiff joint
    loads: Loads  # what truly loads the joints
    lost_motion_rad: np.ndarray  # (6,) full lost motion b_j
    scale: float  # sensor scale error s
    exit_matrix_mm: np.ndarray  # (3, 3) G
    scatter_mm: float  # sigma per axis of the pose-to-pose scatter
    thermal_mm: float  # growth of the longest link over the collection
    transmission_rad: np.ndarray = field(default_factory=lambda: np.zeros(6))  # (6,) A_j
    transmission_phase_rad: np.ndarray = field(default_factory=lambda: np.zeros(6))  # phi_j
    transmission_period_rad: float = np.radians(3.6)  # P

    def joint_offsets_rad(self, q_rad: np.ndarray, geometry: Geometry, hook_mm: np.ndarray,
                          anchor_mm: np.ndarray, length_mm: np.ndarray,
                          approach: np.ndarray | None,
                          rates: tuple[np.ndarray, np.ndarray] | None = None) -> np.ndarray:
        """Link minus motor angle (N, 6): compliance plus lost motion (approach (N, 6) or
        (6,) signs of the last motion of each joint; None: every joint from below, +1).
        rates (qd rad/s, qdd rad/s^2, each (N, 6)): the arm moves, and its inertia loads
        the joints as well (`statics.load_accelerations_m_s2`)."""
        offsets = np.zeros(np.shape(np.atleast_2d(q_rad)))
        if np.any(self.compliance_rad_per_nm):
            accel = None if rates is None else load_accelerations_m_s2(
                q_rad, rates[0], rates[1], geometry, self.loads)
            tau = joint_torques_nm(q_rad, geometry, self.loads, hook_mm, anchor_mm, length_mm,
                                   accel)
            offsets += tau * self.compliance_rad_per_nm
        if np.any(self.lost_motion_rad):
            signs = np.ones(6) if approach is None else np.asarray(approach, float)
            offsets -= 0.5 * self.lost_motion_rad * signs
        if np.any(self.transmission_rad):
            offsets += self.transmission_rad * np.sin(
                2.0 * np.pi * np.atleast_2d(q_rad) / self.transmission_period_rad
                + self.transmission_phase_rad)
        return offsets

    def reading_mm(self, hook_mm: np.ndarray, anchor_mm: np.ndarray, cable_zero_mm: float
                   ) -> np.ndarray:
        """What the sensor reads (N,) for true hook positions (N, 3), before its noise."""
        offset = np.atleast_2d(hook_mm) - anchor_mm
        u = offset / np.linalg.norm(offset, axis=1, keepdims=True)
        exit_point = u @ self.exit_matrix_mm.T
        return (1.0 + self.scale) * np.linalg.norm(offset - exit_point, axis=1) + cable_zero_mm


def draw_errors(config: ErrorsConfig, robot: Robot, loads: Loads, seed: int) -> RealErrors | None:
    """The errors of a cell `[errors]` (`station.config.ErrorsConfig`) for its robot and
    configured loads ([geometry]); None when every error is off."""
    rng = np.random.default_rng(seed + ERRORS_SEED)
    c = config
    if not c.active:
        return None
    compliance = np.zeros(6)
    true_loads = loads
    if c.compliance:
        if robot.stiffness_nm_per_rad is None or robot.masses is None:
            raise ValueError(f"[errors] compliance needs the robot file's [masses] and "
                             f"[stiffness] ({robot.key})")
        spread = c.stiffness_spread
        stiffness = robot.stiffness_nm_per_rad * rng.uniform(1.0 - spread, 1.0 + spread, 6)
        compliance = c.compliance / stiffness
        masses = robot.masses
        factor = 1.0 + c.link_mass_error * rng.standard_normal(6)
        true_masses = LinkMasses(masses.mass_kg * np.clip(factor, 0.2, None), masses.com_mm,
                                 masses.source)
        force = 1.0 + c.cable_force_error * rng.standard_normal()
        true_loads = Loads(true_masses, loads.payload_kg, loads.payload_com_mm,
                           (force * loads.cable_force_n[0], force * loads.cable_force_n[1]),
                           loads.cable_range_mm)
    lost = np.radians(c.backlash_deg) * rng.uniform(0.5, 1.0, 6)
    scale = c.sensor_scale_ppm * 1e-6 * rng.uniform(0.5, 1.0) * rng.choice([-1.0, 1.0])
    exit_matrix = c.exit_mm * rng.standard_normal((3, 3))
    nominal_lengths = np.abs(np.r_[robot.a_mm, robot.d_mm])
    thermal = c.expansion_per_k * c.thermal_rise_k * float(nominal_lengths.max())
    transmission = np.radians(c.transmission_arcmin / 60.0) * rng.uniform(0.5, 1.0, 6)
    phase = rng.uniform(0.0, 2.0 * np.pi, 6) if c.transmission_arcmin else np.zeros(6)
    return RealErrors(compliance, true_loads, lost, float(scale), exit_matrix,
                      c.repeatability_mm / RP_PER_SIGMA, float(thermal), transmission, phase,
                      float(np.radians(c.transmission_period_deg)))


def scatter_mm(errors: RealErrors | None, seed: int, move: int) -> np.ndarray:
    """The hook's repeatability scatter (3,) at move `move` (the same move, the same draw)."""
    if errors is None or not errors.scatter_mm or move < 0:
        return np.zeros(3)
    return np.random.default_rng([seed, ERRORS_SEED, move]).normal(0.0, errors.scatter_mm, 3)
