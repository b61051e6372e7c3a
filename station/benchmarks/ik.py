"""Inverse-kinematics benchmark: the closed-form nominal IK and the calibrated IK.

The calibration is a virtual cell's hidden truth (seeded deviations of the size a real
IRB 120 has), so "reproduces the intended pose" is exact: the corrected joints put the
true TCP (the cell's hook) where the nominal model put it. Targets are uniform inside the
joint limits; the figures are also given for the targets clear of the singularities
(10 deg from the elbow, 5 deg from the wrist singularity, the wrist centre 50 mm from
axis 1), because near them the true robot may not reach a nominal pose in the same
configuration at all (those targets are reported as not converged, not hidden).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np

from station.compensate import irb120_ik
from station.compensate.calibrated_ik import solve_pose
from station.compensate.frames import rotation_error
from station.compensate.pose import forward_pose, with_tool
from station.model.kinematics import Geometry
from station.robots import load_robot
from station.sim.truth import make_truth


def clear_of_singularities(robot, q_deg: np.ndarray) -> np.ndarray:
    """(N,) bool: 10 deg from the elbow, 5 deg from the wrist singularity, |rho| > 50 mm."""
    a2, a3, d4 = robot.a_mm[1], robot.a_mm[2], robot.d_mm[3]
    elbow = q_deg[:, 2] + np.degrees(np.arctan2(d4, a3))
    t2 = np.radians(q_deg[:, 1]) + robot.theta_offset_rad[1]
    t23 = t2 + np.radians(q_deg[:, 2])
    rho = robot.a_mm[0] + a2 * np.cos(t2) + a3 * np.cos(t23) - d4 * np.sin(t23)
    return (np.abs(elbow) > 10) & (np.abs(q_deg[:, 4]) > 5) & (np.abs(rho) > 50)


def _median_time(function: Callable[[], Any], repeats: int) -> tuple[float, Any]:
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        times.append(time.perf_counter() - start)
    return float(np.median(times)), result


def run_ik_bench(n: int = 1000, seed: int = 0, repeats: int = 5) -> dict[str, Any]:
    robot = load_robot("irb120")
    truth = make_truth(seed, [400.0, -300.0, 0.0], [25.0, 0.0, 45.0], -50.0)
    hook = truth.hook_mm
    nominal = with_tool(Geometry.nominal(robot), hook)
    calibrated = truth.layout.geometry(truth.values)
    rng = np.random.default_rng(seed)

    q_closed = np.radians(rng.uniform(robot.joint_min_deg, robot.joint_max_deg, (10 * n, 6)))
    flange = forward_pose(q_closed, Geometry.nominal(robot))
    closed_s, (solutions, valid) = _median_time(
        lambda: irb120_ik.inverse_kinematics(robot, flange.rotation, flange.position_mm), repeats
    )
    back = forward_pose(solutions[valid], Geometry.nominal(robot))
    target = np.repeat(flange.position_mm[:, None], 8, axis=1)[valid]
    closed_error = float(np.max(np.linalg.norm(back.position_mm - target, axis=1)))

    q_deg = rng.uniform(robot.joint_min_deg, robot.joint_max_deg, (n, 6))
    intended = forward_pose(np.radians(q_deg), nominal)
    calibrated_s, result = _median_time(
        lambda: solve_pose(calibrated, intended.position_mm, intended.rotation, np.radians(q_deg)),
        repeats,
    )
    reached = forward_pose(result.joints_rad, calibrated)
    position = np.linalg.norm(reached.position_mm - intended.position_mm, axis=1)
    angle = np.degrees(rotation_error(reached.rotation, intended.rotation)[1])
    clear = clear_of_singularities(robot, q_deg)
    converged = result.converged
    return {
        "calibration": f"virtual cell seed {seed} truth",
        "closed_form": {
            "n_poses": int(q_closed.shape[0]), "configurations": 8, "time_s": closed_s,
            "max_fk_error_mm": closed_error,
        },
        "calibrated": {
            "n_targets": n, "time_s": calibrated_s, "iterations": int(result.iterations),
            "converged": int(converged.sum()),
            "max_position_error_mm": float(position[converged].max()),
            "max_rotation_error_deg": float(angle[converged].max()),
            "clear_of_singularities": int(clear.sum()),
            "converged_clear": int((converged & clear).sum()),
            "not_converged_near_singularity": int((~converged & ~clear).sum()),
        },
    }


def format_ik(doc: dict[str, Any]) -> str:
    c, k = doc["closed_form"], doc["calibrated"]
    return "\n".join([
        f"# Inverse kinematics ({doc['calibration']})",
        "",
        "| figure | measured |",
        "|---|---|",
        f"| closed-form nominal IK, {c['n_poses']:,} poses x 8 configurations | "
        f"{c['time_s'] * 1e3:.1f} ms; FK of every solution within {c['max_fk_error_mm']:.1e} mm |",
        f"| calibrated IK, {k['n_targets']:,} random targets in the joint limits | "
        f"{k['time_s'] * 1e3:.1f} ms ({k['iterations']} iterations at most) |",
        f"| converged | {k['converged']} of {k['n_targets']}; {k['converged_clear']} of the "
        f"{k['clear_of_singularities']} clear of singularities |",
        f"| not converged (near a singularity: the true robot cannot reach the pose in that "
        f"configuration) | {k['n_targets'] - k['converged']} "
        f"({k['not_converged_near_singularity']} near a singularity) |",
        f"| max error of the converged | {k['max_position_error_mm']:.1e} mm, "
        f"{k['max_rotation_error_deg']:.1e} deg |",
        "",
    ])
