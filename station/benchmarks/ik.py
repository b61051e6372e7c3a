"""Inverse-kinematics benchmark: the closed-form nominal IK and the calibrated IK.

`family_check` is the acceptance of the IK for every robot file: N random reachable poses
(joints uniform in the limits), every configuration the closed form returns, FK(IK(x)) - x
in mm and deg; then the same through the calibrated IK, with a calibration drawn from the
robot's prior (each DH parameter N(0, tolerance), `[tolerances]`), the targets the
calibrated robot's own poses and each configuration's nominal solution the start.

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
from collections.abc import Sequence
from typing import Any

import numpy as np

from station.benchmarks.measure import run_times
from station.compensate import ik
from station.compensate.calibrated_ik import solve_pose
from station.compensate.frames import rotation_error
from station.compensate.pose import Pose, forward_pose, with_tool
from station.errors import StationError
from station.model.kinematics import Geometry
from station.model.parameters import HOOK, N_PARAMETERS, ParameterLayout
from station.robots import Robot, load_robot, robot_keys
from station.sim.truth import make_truth

IRB120_REACH_MM = 580.0  # the singularity margin of the wrist centre scales from it
FAMILY_TCP_MM = np.array([20.0, 0.0, 100.0])  # a tool in DH frame 6 for the calibrated check


def clear_of_singularities(robot: Robot, q_deg: np.ndarray) -> np.ndarray:
    """(N,) bool: 10 deg from the elbow, 5 deg from the wrist singularity, |rho| > 50 mm
    (on the IRB 120; in proportion to the reach on a larger arm)."""
    a2, a3, d4 = robot.a_mm[1], robot.a_mm[2], robot.d_mm[3]
    elbow = q_deg[:, 2] + np.degrees(np.arctan2(d4, a3))
    t2 = np.radians(q_deg[:, 1]) + robot.theta_offset_rad[1]
    t23 = t2 + np.radians(q_deg[:, 2])
    rho = robot.a_mm[0] + a2 * np.cos(t2) + a3 * np.cos(t23) - d4 * np.sin(t23)
    margin = 50.0 * max(1.0, robot.wrist_reach_mm / IRB120_REACH_MM)
    return (np.abs(elbow) > 10) & (np.abs(q_deg[:, 4]) > 5) & (np.abs(rho) > margin)


def run_ik_bench(n: int = 1000, seed: int = 0, repeats: int = 5) -> dict[str, Any]:
    robot = load_robot("irb120")
    truth = make_truth(seed, [400.0, -300.0, 0.0], [25.0, 0.0, 45.0], -50.0)
    hook = truth.hook_mm
    nominal = with_tool(Geometry.nominal(robot), hook)
    calibrated = truth.layout.geometry(truth.values)
    rng = np.random.default_rng(seed)

    q_closed = np.radians(rng.uniform(robot.joint_min_deg, robot.joint_max_deg, (10 * n, 6)))
    flange = forward_pose(q_closed, Geometry.nominal(robot))
    closed_times, (solutions, valid) = run_times(
        lambda: ik.inverse_kinematics(robot, flange.rotation, flange.position_mm), repeats
    )
    back = forward_pose(solutions[valid], Geometry.nominal(robot))
    target = np.repeat(flange.position_mm[:, None], 8, axis=1)[valid]
    closed_error = float(np.max(np.linalg.norm(back.position_mm - target, axis=1)))

    q_deg = rng.uniform(robot.joint_min_deg, robot.joint_max_deg, (n, 6))
    intended = forward_pose(np.radians(q_deg), nominal)
    calibrated_times, result = run_times(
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
            "n_poses": int(q_closed.shape[0]), "configurations": 8,
            "time_s": float(np.median(closed_times)),
            "max_fk_error_mm": closed_error,
        },
        "calibrated": {
            "n_targets": n, "time_s": float(np.median(calibrated_times)),
            "iterations": int(result.iterations),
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


def prior_calibration(robot: Robot, rng: np.random.Generator) -> Geometry:
    """A calibrated geometry drawn from the robot's prior: each of the 24 DH entries of
    `station.model.parameters` N(0, its tolerance), the tool FAMILY_TCP_MM."""
    layout = ParameterLayout.for_robot(robot)
    tol = robot.tolerances
    if tol is None:
        raise StationError(f"robot {robot.key!r} has no [tolerances]: no prior to draw from")
    sigma = []
    for i in range(6):
        second = np.radians(tol.hayati_beta_deg) if i in robot.hayati_links else tol.length_mm
        sigma += [tol.length_mm, second, np.radians(tol.twist_deg),
                  np.radians(tol.joint_zero_deg)]
    values = np.zeros(N_PARAMETERS)
    values[:24] = rng.normal(0.0, sigma)
    values[HOOK] = FAMILY_TCP_MM
    return layout.geometry(values)


def _pose_errors(reached: Pose, target_p: np.ndarray, target_r: np.ndarray
                 ) -> tuple[np.ndarray, np.ndarray]:
    """(N,) position error mm and (N,) rotation error deg."""
    return (np.linalg.norm(reached.position_mm - target_p, axis=1),
            np.degrees(rotation_error(reached.rotation, target_r)[1]))


def family_check(robot: Robot, n: int = 10_000, seed: int = 0) -> dict[str, Any]:
    """The IK acceptance for one robot file (see the module docstring): max errors of the
    closed form over every configuration of n poses, and of the calibrated IK from each."""
    rng = np.random.default_rng(seed)
    q = np.radians(rng.uniform(robot.joint_min_deg, robot.joint_max_deg, (n, 6)))
    nominal = Geometry.nominal(robot)
    pose = forward_pose(q, nominal)
    start = time.perf_counter()
    solutions, valid = ik.inverse_kinematics(robot, pose.rotation, pose.position_mm)
    closed_s = time.perf_counter() - start
    target_p = np.repeat(pose.position_mm[:, None], 8, axis=1)[valid]
    target_r = np.repeat(pose.rotation[:, None], 8, axis=1)[valid]
    position, angle = _pose_errors(forward_pose(solutions[valid], nominal), target_p, target_r)
    cfx = ik.confdata(robot, solutions[valid])[:, 3]
    index = np.broadcast_to(np.arange(8), valid.shape)[valid]

    calibrated = prior_calibration(robot, rng)
    tcp = calibrated.hook_mm
    truth_pose = forward_pose(q, calibrated)  # the calibrated robot's own, reachable poses
    flange_p = truth_pose.position_mm - np.einsum("nij,j->ni", truth_pose.rotation, tcp)
    starts, start_ok = ik.inverse_kinematics(robot, truth_pose.rotation, flange_p)
    rows = np.flatnonzero(start_ok.ravel())
    begin = starts.reshape(-1, 6)[rows]
    goal_p = np.repeat(truth_pose.position_mm, 8, axis=0)[rows]
    goal_r = np.repeat(truth_pose.rotation, 8, axis=0)[rows]
    start = time.perf_counter()
    result = solve_pose(calibrated, goal_p, goal_r, begin)
    calibrated_s = time.perf_counter() - start
    cal_position, cal_angle = _pose_errors(forward_pose(result.joints_rad, calibrated),
                                           goal_p, goal_r)
    same = ik.confdata(robot, result.joints_rad)[:, 3] == ik.confdata(robot, begin)[:, 3]
    clear = clear_of_singularities(robot, np.degrees(begin))
    ok = result.converged
    own = (rows % 8) == np.repeat(ik.confdata(robot, q)[:, 3], 8)[rows]  # q's configuration
    return {
        "robot": robot.key, "model": robot.model, "n_poses": n, "seed": seed,
        "closed_form": {
            "solutions": int(valid.sum()), "per_configuration": valid.sum(axis=0).tolist(),
            "time_s": closed_s, "max_position_error_mm": float(position.max()),
            "max_rotation_error_deg": float(angle.max()),
            "cfx_matches_index": float(np.mean(cfx == index)),
        },
        "calibrated": {
            "starts": int(rows.size), "converged": int(ok.sum()), "time_s": calibrated_s,
            "clear_of_singularities": int(clear.sum()),
            "converged_clear": int((ok & clear).sum()),
            "same_configuration": int((ok & same).sum()),
            "own_configuration": int(own.sum()), "own_converged": int((own & ok).sum()),
            "max_position_error_mm": float(cal_position[ok].max()) if ok.any() else None,
            "max_rotation_error_deg": float(cal_angle[ok].max()) if ok.any() else None,
        },
    }


def run_family(keys: Sequence[str] | None = None, n: int = 10_000, seed: int = 0
               ) -> list[dict[str, Any]]:
    """`family_check` for each robot key (default: every robot file)."""
    return [family_check(load_robot(key), n, seed) for key in (keys or robot_keys())]


def format_family(docs: list[dict[str, Any]]) -> str:
    lines = ["# Inverse kinematics of every robot file (FK(IK(x)) - x)", "",
             "| robot | poses | closed form: solutions, max mm, max deg | calibrated (prior "
             "draw): converged of starts (clear of singularities), max mm, max deg |",
             "|---|---|---|---|"]
    for d in docs:
        c, k = d["closed_form"], d["calibrated"]
        cal = ("-" if k["max_position_error_mm"] is None else
               f"{k['max_position_error_mm']:.1e} mm, {k['max_rotation_error_deg']:.1e} deg")
        lines.append(
            f"| {d['model']} | {d['n_poses']:,} | {c['solutions']:,} (8 configurations), "
            f"{c['max_position_error_mm']:.1e} mm, {c['max_rotation_error_deg']:.1e} deg | "
            f"{k['converged']:,} of {k['starts']:,} ({k['converged_clear']:,} of "
            f"{k['clear_of_singularities']:,} clear; {k['own_converged']:,} of "
            f"{k['own_configuration']:,} in the pose's own configuration), {cal} |")
    return "\n".join([*lines, ""])
