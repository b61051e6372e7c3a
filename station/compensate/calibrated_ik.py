r"""Inverse kinematics on the calibrated model: the joints that put the TCP at a target pose.

For a target TCP position p* and flange orientation R* (the tool's own rotation is fixed
in the flange, so matching the flange orientation matches the TCP's), find q with

    e(q) = [p(q) - p*;  L vee(R(q) R*^T)] = 0,

p, R from the calibrated geometry with its tool point set to the TCP. Damped Newton
(Levenberg-Marquardt with a tiny fixed damping, Wampler 1986; Nakamura & Hanafusa 1986):

    dq = -(J^T J + lambda^2 I)^-1 J^T e,   J = de/dq (the geometric Jacobian, `pose`),

halved until |e| decreases (a backtracking line search, Dennis & Schnabel 1996, ch. 6),

started from the nominal solution, which is within a few hundredths of a degree of the
answer, so the iteration converges quadratically in 2-4 steps. L (mm) weights the rotation
rows so that both halves of e have comparable size; lambda^2 is 1e-12 of the mean
diagonal of J^T J, which leaves the fixed point exact and only matters near singularities.
All N targets iterate together as (N, 6, 6) batches; converged targets stop changing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.compensate.frames import rotation_error
from station.compensate.pose import forward_pose_and_jacobian
from station.model.kinematics import Geometry

ROTATION_LENGTH_MM = 300.0
POSITION_TOLERANCE_MM = 1e-9
ROTATION_TOLERANCE_RAD = 1e-11
MAX_ITERATIONS = 30
DAMPING = 1e-12
MAX_HALVINGS = 10
STALL = 1e-3  # a step that shrinks |e| by less than this fraction ends the search


@dataclass(frozen=True)
class IkResult:
    """Joints (N, 6) rad, and per target the remaining error and whether it converged."""

    joints_rad: np.ndarray
    position_error_mm: np.ndarray  # (N,) |p(q) - p*|
    rotation_error_rad: np.ndarray  # (N,) angle of R(q) R*^T
    converged: np.ndarray  # (N,) bool
    iterations: int


def _errors(
    q: np.ndarray, geometry: Geometry, target_p: np.ndarray, target_r: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Weighted error vectors e (N, 6) and Jacobians de/dq (N, 6, 6)."""
    pose, jacobian = forward_pose_and_jacobian(q, geometry)
    dr, _ = rotation_error(pose.rotation, target_r)
    error = np.concatenate([pose.position_mm - target_p, ROTATION_LENGTH_MM * dr], axis=1)
    jacobian[:, 3:] *= ROTATION_LENGTH_MM
    return error, jacobian


def _converged(error: np.ndarray, factor: float = 1.0) -> np.ndarray:
    position = np.linalg.norm(error[:, :3], axis=1)
    rotation = np.linalg.norm(error[:, 3:], axis=1) / ROTATION_LENGTH_MM
    return (position <= factor * POSITION_TOLERANCE_MM) & (
        rotation <= factor * ROTATION_TOLERANCE_RAD
    )


def solve_pose(
    geometry: Geometry,
    position_mm: np.ndarray,
    rotation: np.ndarray,
    start_rad: np.ndarray,
    max_iterations: int = MAX_ITERATIONS,
) -> IkResult:
    """Joints that put geometry's tool point at position_mm (N, 3) with the flange at
    rotation (N, 3, 3), from start_rad (N, 6).

    Each Newton step is halved (up to MAX_HALVINGS times) until |e| decreases, so a
    target the calibrated robot cannot reach ends at its nearest pose, not far away.
    """
    q = np.array(start_rad, float, ndmin=2)
    target_p = np.asarray(position_mm, float).reshape(-1, 3)
    target_r = np.asarray(rotation, float).reshape(-1, 3, 3)
    active = np.arange(q.shape[0])
    error, jacobian = _errors(q, geometry, target_p, target_r)
    iterations = 0
    while active.size and iterations < max_iterations:
        done = _converged(error)
        active, error, jacobian = active[~done], error[~done], jacobian[~done]
        if not active.size:
            break
        iterations += 1
        normal = np.swapaxes(jacobian, 1, 2) @ jacobian
        damping = DAMPING * np.trace(normal, axis1=1, axis2=2) / 6.0
        normal += damping[:, None, None] * np.eye(6)
        gradient = np.einsum("nji,nj->ni", jacobian, error)
        step = -np.linalg.solve(normal, gradient[..., None])[..., 0]
        size = np.linalg.norm(error, axis=1)
        pending = np.ones(active.size, bool)  # trial step not yet accepted
        stalled = np.zeros(active.size, bool)
        for _ in range(MAX_HALVINGS + 1):
            rows = np.flatnonzero(pending)
            trial = q[active[rows]] + step[rows]
            trial_error, trial_jacobian = _errors(
                trial, geometry, target_p[active[rows]], target_r[active[rows]]
            )
            trial_size = np.linalg.norm(trial_error, axis=1)
            better = trial_size < size[rows]
            accepted = rows[better]
            q[active[accepted]] = trial[better]
            error[accepted], jacobian[accepted] = trial_error[better], trial_jacobian[better]
            stalled[accepted] = trial_size[better] > (1.0 - STALL) * size[accepted]
            pending[accepted] = False
            step[pending] *= 0.5
            if not pending.any():
                break
        # no step decreases |e| (much): the nearest reachable pose, or round-off; stop there.
        # Newton converges quadratically, so a converging target never stalls before the end.
        keep = ~pending & (~stalled | _converged(error))
        active, error, jacobian = active[keep], error[keep], jacobian[keep]
    pose, _ = forward_pose_and_jacobian(q, geometry)
    _, angle = rotation_error(pose.rotation, target_r)
    position_error = np.linalg.norm(pose.position_mm - target_p, axis=1)
    converged = (position_error <= 10 * POSITION_TOLERANCE_MM) & (
        angle <= 10 * ROTATION_TOLERANCE_RAD
    )
    return IkResult(q, position_error, angle, converged, iterations)
