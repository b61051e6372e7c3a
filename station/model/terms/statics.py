r"""Joint torques of a serial arm at rest: gravity on its links and payload, and the cable's pull.

A joint j (axis z_{j-1} through o_{j-1}, the DH frame before link j) carries the moment,
about its own axis, of every load on the links beyond it:

    tau_j = z_{j-1} . sum_{i >= j} (r_i - o_{j-1}) x F_i

with, per link i, its weight F_i = m_i g at its centre of mass r_i = o_i + R_i c_i (the
robot file's `[masses]`, c_i in DH frame i), the payload's weight at its centre of mass
on the flange, and the drawstring's pull at the hook, F = F(L) (P0 - p) / |P0 - p|: the
sensor's spring force, linear in the cable length between the values at the two ends
of its range (the cell's [geometry] cable_force_n). Gravity is -9.81 m/s^2 along the base
z axis (a floor-mounted robot). A joint's elastic deflection is then dq_j = tau_j / k_j
(Dumas et al., "Joint stiffness identification of industrial serial robots", Robotica
2011: the joints, not the links, carry the compliance of an industrial arm).

The sums run from the flange inward: M_j = sum_{i >= j} r_i x F_i - o_{j-1} x sum F_i.
Positions in mm, forces in N, torques returned in N m.

An arm in motion (a flying collection) carries its links' inertia too. By d'Alembert's
principle each point mass then weighs F_i = m_i (g - a_i), a_i the acceleration of its
centre of mass (`load_accelerations_m_s2`: the second time difference of the centres
along the joint trajectory q(t +- h) = q +- qd h + qdd h^2 / 2, Coriolis and centripetal
terms included). The links are point masses at their centres: their own rotational
inertia is left out (a first approximation; Siciliano et al., Robotics, ch. 7).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.model.kinematics import Geometry
from station.robots import LinkMasses

GRAVITY_M_S2 = 9.81


@dataclass(frozen=True)
class Loads:
    """What loads the joints: the links (robot file), the payload on the flange (mass in
    kg, centre of mass in the flange frame, mm) and the cable's spring force at the ends
    of the cable range (N at the shortest and at the longest length, mm)."""

    masses: LinkMasses | None
    payload_kg: float = 0.0
    payload_com_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cable_force_n: tuple[float, float] = (0.0, 0.0)
    cable_range_mm: tuple[float, float] = (100.0, 1000.0)

    def cable_force(self, length_mm: np.ndarray) -> np.ndarray:
        """F(L), N: linear between the two ends of the range (extrapolated beyond)."""
        (f0, f1), (l0, l1) = self.cable_force_n, self.cable_range_mm
        return f0 + (f1 - f0) * (np.asarray(length_mm, float) - l0) / (l1 - l0)

    @property
    def any(self) -> bool:
        return bool(self.masses is not None or self.payload_kg or any(self.cable_force_n))

    def to_json(self) -> dict:
        return {"link_masses_kg": None if self.masses is None
                else [float(v) for v in self.masses.mass_kg],
                "link_masses_source": "" if self.masses is None else self.masses.source,
                "payload_kg": float(self.payload_kg),
                "payload_com_mm": [float(v) for v in self.payload_com_mm],
                "cable_force_n": [float(v) for v in self.cable_force_n],
                "cable_range_mm": [float(v) for v in self.cable_range_mm]}


def link_transforms(q_rad: np.ndarray, geometry: Geometry) -> np.ndarray:
    """T_0 .. T_6 (N, 7, 4, 4) of the chain T_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i)
    Rx(alpha_i) Ry(beta_i), for one parameter set (shapes (6,))."""
    q = np.atleast_2d(np.asarray(q_rad, float))
    n = q.shape[0]
    out = np.zeros((n, 7, 4, 4))
    out[:, 0] = np.eye(4)
    for i in range(6):
        theta = q[:, i] + float(geometry.theta_offset_rad[i])
        ct, st = np.cos(theta), np.sin(theta)
        ca, sa = np.cos(geometry.alpha_rad[i]), np.sin(geometry.alpha_rad[i])
        cb, sb = np.cos(geometry.beta_rad[i]), np.sin(geometry.beta_rad[i])
        link = np.zeros((n, 4, 4))
        # Rz(theta) Tz(d) Tx(a) Rx(alpha) Ry(beta)
        rx_ry = np.array([[cb, 0.0, sb], [sa * sb, ca, -sa * cb], [-ca * sb, sa, ca * cb]])
        rz = np.zeros((n, 3, 3))
        rz[:, 0, 0], rz[:, 0, 1], rz[:, 1, 0], rz[:, 1, 1], rz[:, 2, 2] = ct, -st, st, ct, 1.0
        link[:, :3, :3] = rz @ rx_ry
        link[:, 0, 3] = ct * geometry.a_mm[i]
        link[:, 1, 3] = st * geometry.a_mm[i]
        link[:, 2, 3] = geometry.d_mm[i]
        link[:, 3, 3] = 1.0
        out[:, i + 1] = out[:, i] @ link
    return out


def mass_centres_mm(frames: np.ndarray, loads: Loads) -> np.ndarray:
    """(N, 7, 3): the centres of mass of links 1..6 (zeros without `[masses]`) and of the
    payload, base frame, for the chain's frames (`link_transforms`)."""
    origins = frames[:, :, :3, 3]
    points = np.zeros((frames.shape[0], 7, 3))
    if loads.masses is not None:
        points[:, :6] = origins[:, 1:] + np.einsum("nikl,il->nik", frames[:, 1:, :3, :3],
                                                   loads.masses.com_mm)
    flange = frames[:, 6]
    points[:, 6] = flange[:, :3, 3] + flange[:, :3, :3] @ np.asarray(loads.payload_com_mm, float)
    return points


def load_accelerations_m_s2(q_rad: np.ndarray, qd_rad_s: np.ndarray, qdd_rad_s2: np.ndarray,
                            geometry: Geometry, loads: Loads, step_s: float = 1e-3
                            ) -> np.ndarray:
    """(N, 7, 3), m/s^2: the accelerations of the mass centres (`mass_centres_mm`) of an
    arm moving at qd with qdd, by the central second difference along the trajectory's
    second-order expansion (module docstring)."""
    q = np.atleast_2d(np.asarray(q_rad, float))
    qd, qdd = np.atleast_2d(qd_rad_s), np.atleast_2d(qdd_rad_s2)
    half = 0.5 * qdd * step_s**2
    ahead = mass_centres_mm(link_transforms(q + qd * step_s + half, geometry), loads)
    here = mass_centres_mm(link_transforms(q, geometry), loads)
    behind = mass_centres_mm(link_transforms(q - qd * step_s + half, geometry), loads)
    return (ahead - 2.0 * here + behind) / step_s**2 * 1e-3


def joint_torques_nm(q_rad: np.ndarray, geometry: Geometry, loads: Loads,
                     hook_mm: np.ndarray, anchor_mm: np.ndarray, length_mm: np.ndarray,
                     accel_m_s2: np.ndarray | None = None) -> np.ndarray:
    """tau (N, 6), N m, for poses q_rad (N, 6): the module docstring's sum, the hook at
    `hook_mm` (flange frame), the cable from it to `anchor_mm` of length `length_mm` (N,);
    with `accel_m_s2` (N, 7, 3, `load_accelerations_m_s2`) the arm's inertia as well."""
    frames = link_transforms(q_rad, geometry)
    n = frames.shape[0]
    origins = frames[:, :, :3, 3]  # (N, 7, 3)
    weight = np.array([0.0, 0.0, -GRAVITY_M_S2])
    points = np.zeros((n, 8, 3))  # loads 0..5 on links 1..6, load 6 payload, 7 cable
    forces = np.zeros((n, 8, 3))
    link_of = np.r_[np.arange(1, 7), 6, 6]
    points[:, :7] = mass_centres_mm(frames, loads)
    felt = np.broadcast_to(weight, (n, 7, 3)) if accel_m_s2 is None else weight - accel_m_s2
    if loads.masses is not None:
        forces[:, :6] = loads.masses.mass_kg[None, :, None] * felt[:, :6]
    flange = frames[:, 6]
    forces[:, 6] = loads.payload_kg * felt[:, 6]
    hook = flange[:, :3, 3] + flange[:, :3, :3] @ np.asarray(hook_mm, float)
    towards = np.asarray(anchor_mm, float) - hook
    towards /= np.linalg.norm(towards, axis=1, keepdims=True)
    points[:, 7] = hook
    forces[:, 7] = loads.cable_force(length_mm)[:, None] * towards
    torques = np.empty((n, 6))
    for j in range(6):  # joint j + 1 turns links j + 1 .. 6
        beyond = link_of >= j + 1
        moment = np.cross(points[:, beyond] - origins[:, j, None], forces[:, beyond]).sum(axis=1)
        torques[:, j] = np.einsum("nk,nk->n", frames[:, j, :3, 2], moment)
    return torques / 1000.0
