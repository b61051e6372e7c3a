"""A virtual cell with an error the model lacks: does the compensation still help everywhere?

fixtures/cells/sim-unmodelled.toml is sim-real.toml plus the strain-wave gears'
transmission error (`station.sim.errors`), which no term family models. Per seed: the
whole job (`run.pipeline.run_pipeline`: plan, collection, identification with the
defaults), then 300 fresh poses over the robot's whole workspace (uniform in its joint
limits less the cell's margin, the wrist off its singularity, the flange above the
floor; the cable plays no part in where a user sends the robot) compensated with the
cartesian calibration (the hook as the tool) and sent to the true robot. The true hook's
distance from where the nominal model puts it, compensated and not, after removing a
rotation about axis 1 and a shift along it (what one cable cannot see; fitted on the
compensated poses, as `validate.evaluation.truth_errors` does), inside and outside the
calibration's envelope.
Figures, not pass/fail.
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from station.benchmarks.reports import number
from station.compensate.apply import compensate
from station.compensate.frames import Tool
from station.compensate.pose import forward_pose, with_tool
from station.compensate.targets import JOINT_COLUMNS, Targets
from station.config.cell import FIXTURES_DIR, load_config
from station.identify.metrics import length_metrics
from station.model.kinematics import Geometry
from station.model.parameters import HOOK
from station.model.plausibility import judged
from station.plan.design import PlanSettings, joint_ranges
from station.robots import load_robot
from station.run.collection import SimRequest
from station.run.pipeline import PipelineRequest, run_pipeline

CONFIG = str(FIXTURES_DIR / "cells" / "sim-unmodelled.toml")
N_CHECK = 300
SEEDS = (0, 1, 2, 3)
USABLE = ("ok", "outside_envelope")


def _axis1_aligned(true_mm: np.ndarray, intended_mm: np.ndarray, fit_on: np.ndarray
                   ) -> np.ndarray:
    """true_mm turned about axis 1 and shifted along it onto intended_mm, the rotation
    and shift fitted on the rows `fit_on` (validate.evaluation.truth_errors)."""
    a, b = true_mm[fit_on], intended_mm[fit_on]
    phi = np.arctan2(np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]),
                     np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1]))
    c, s = np.cos(phi), np.sin(phi)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return true_mm @ rotation.T + np.array([0.0, 0.0, float(np.mean(b[:, 2] - a[:, 2]))])


FLOOR_MM = 50.0  # the flange stays this far above the base plane


def whole_workspace(settings: PlanSettings, n: int, rng: np.random.Generator) -> np.ndarray:
    """`n` poses (deg) uniform in the joint limits less the cell's margin, |q5| off the
    wrist singularity as the cell asks, the flange above FLOOR_MM."""
    robot = load_robot(settings.robot)
    low, high = joint_ranges(robot, settings.workspace)
    nominal = Geometry.nominal(robot)
    found: list[np.ndarray] = []
    while sum(len(f) for f in found) < n:
        q = rng.uniform(low, high, (4 * n, 6))
        z = forward_pose(np.radians(q), nominal).position_mm[:, 2]
        ok = (np.abs(q[:, 4]) >= settings.workspace.min_abs_q5_deg) & (z > FLOOR_MM)
        found.append(q[ok])
    return np.concatenate(found)[:n]


def unmodelled_mm(truth: Any, joints_deg: np.ndarray) -> np.ndarray:
    """(N,) how far the transmission error alone moves the true hook at `joints_deg`: what
    a calibration that knew every other true parameter would still leave (its floor)."""
    if truth.errors is None:
        return np.zeros(joints_deg.shape[0])
    geometric = dataclasses.replace(truth, errors=dataclasses.replace(
        truth.errors, transmission_rad=np.zeros(6)))
    return np.linalg.norm(truth.hook_position_mm(joints_deg)
                          - geometric.hook_position_mm(joints_deg), axis=1)


def compensated_truth(calibration: Any, truth: Any, joints_deg: np.ndarray) -> dict[str, Any]:
    """{inside, outside, all}: {n_poses, compensated, uncompensated} true 3D metrics (mm)
    of `joints_deg` as targets, their RMS ratio and the floor's (`unmodelled_mm`), and how
    many targets could not be compensated."""
    robot = calibration.layout.robot
    names = [f"t{k}" for k in range(joints_deg.shape[0])]
    text = [[repr(float(v)) for v in row] for row in joints_deg]
    targets = Targets("truth", "joints", names, JOINT_COLUMNS, text, joints_deg=joints_deg)
    hook = calibration.values[HOOK]
    result = compensate(calibration, targets, Tool.from_dh(hook, robot.tool0_rz_rad, "hook"))
    usable = np.array([s in USABLE for s in result.status], bool)
    nominal = with_tool(Geometry.nominal(robot), hook)
    intended = forward_pose(np.radians(joints_deg), nominal).position_mm
    compensated = truth.hook_position_mm(np.where(usable[:, None], result.corrected_deg,
                                                  joints_deg))
    uncompensated = truth.hook_position_mm(joints_deg)
    aligned_c = _axis1_aligned(compensated, intended, usable)
    aligned_u = _axis1_aligned(uncompensated, intended, usable)
    unmodelled = unmodelled_mm(truth, joints_deg)
    inside = np.asarray(result.in_envelope, bool)
    doc: dict[str, Any] = {"not_compensated": int((~usable).sum())}
    for name, rows in (("inside", usable & inside), ("outside", usable & ~inside),
                       ("all", usable)):
        if not rows.any():
            doc[name] = None
            continue
        c = np.linalg.norm(aligned_c[rows] - intended[rows], axis=1)
        u = np.linalg.norm(aligned_u[rows] - intended[rows], axis=1)
        rms_u = np.sqrt(np.mean(u**2))
        doc[name] = {"n_poses": int(rows.sum()), "compensated": length_metrics(c),
                     "uncompensated": length_metrics(u),
                     "ratio": float(np.sqrt(np.mean(c**2)) / rms_u),
                     "floor_ratio": float(np.sqrt(np.mean(unmodelled[rows]**2)) / rms_u)}
    return doc


def run_one(seed: int, out: Path, *, time_scale: float = 0.01,
            config_path: str = CONFIG) -> dict[str, Any]:
    """One seed: the whole job, the calibration's own figures, the compensated truth."""
    config = load_config(config_path)
    request = PipelineRequest(cell=config, sim=SimRequest(seed=seed, time_scale=time_scale),
                              cv_folds=10, truth_poses=N_CHECK)
    result = run_pipeline(request, out, report=lambda _: None)
    cell = result.collect.cell  # type: ignore[union-attr]
    cal = result.calibrations["cartesian"]
    settings = config.plan_settings(n=request.n_poses, seed=seed)
    joints = whole_workspace(settings, N_CHECK, np.random.default_rng(seed + 7919))
    final = cal.report.final or {}
    return {"seed": seed,
            "chosen": final.get("chosen"),
            "beyond_tolerance": [p["name"] for p in cal.to_json()["parameters"]
                                 if judged(p)["plausible"] is False],
            "cv_rmse_mm": (cal.metrics.get("cv") or {}).get("rmse_mm"),
            "truth_3d_rmse_mm": result.truth["cartesian"]["position_3d_mm"],
            "compensated_truth": compensated_truth(cal, cell.settled_truth, joints)}


def run_unmodelled(seeds: tuple[int, ...] = SEEDS, *, time_scale: float = 0.01,
                   log: Callable[[str], None] | None = None) -> dict[str, Any]:
    """{config, n_check, rows}: one row per seed (see the module docstring)."""
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-unmodelled-") as tmp:
        for seed in seeds:
            if log:
                log(f"sim-unmodelled seed {seed} ...")
            rows.append(run_one(seed, Path(tmp) / f"seed{seed}", time_scale=time_scale))
    return {"config": Path(CONFIG).name, "n_check": N_CHECK, "rows": rows}


def format_markdown(doc: dict[str, Any]) -> str:
    """The table of `run_unmodelled`'s rows."""
    lines = [f"{doc['config']}: {doc['n_check']} fresh poses over the workspace, true 3D RMSE "
             "(mm) of the hook at its targets, compensated / uncompensated",
             "", "| seed | chosen | beyond 5 tolerances | cv mm | aligned 3D mm | inside n | "
             "inside comp | inside uncomp | inside ratio (floor) | outside n | outside comp | "
             "outside uncomp | outside ratio (floor) |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for row in doc["rows"]:
        t = row["compensated_truth"]
        cells = [str(row["seed"]), str(row["chosen"]),
                 ", ".join(row["beyond_tolerance"]) or "none", number(row["cv_rmse_mm"]),
                 number(row["truth_3d_rmse_mm"]["calibrated"]["rmse_mm"])]
        for part in ("inside", "outside"):
            p = t[part]
            cells += (["0", "-", "-", "-"] if p is None else
                      [str(p["n_poses"]), number(p["compensated"]["rmse_mm"]),
                       number(p["uncompensated"]["rmse_mm"]),
                       f"{p['ratio']:.2f} ({p['floor_ratio']:.2f})"])
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)
