"""Extrapolation benchmark: calibrate on narrow poses, check on wide ones (virtual cell).

A calibration is judged where a user sends the robot, not only where it was measured.
For each seed a virtual cell (station.sim.truth: hidden true kinematics, anchor, hook,
cable zero) is measured on 120 poses drawn uniformly inside the RobotCali data's joint
ranges (joints 4 and 5 held within 1.4 and 7.4 deg, joint 6 within 9 deg), with the
cell's length noise and joint readout rounding, then identified with ukf-slm for both
models, `--prior none` (the paper's unregularised fit) and `--prior tolerance` (MAP, the
default). Each calibration is checked on 300 wide poses over the reachable workspace
within the cable range (station.sim.truth_check) and on 300 fresh narrow ones:

  - cable-length RMSE against the TRUE lengths (what a cable residual would show);
  - aligned 3D hook RMSE (what the flange really does), nominal beside both;
  - how many wide poses the calibration's envelope flags as outside.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from station.config.cell import CellConfig, load_config
from station.identify.calibrate import Settings, calibrate
from station.identify.prior import GeometrySigma
from station.model.data import PoseData, write_csv
from station.model.measurement import MODELS
from station.sim.cell import SimSettings, VirtualCell
from station.sim.truth_check import position_3d_mm, truth_check, truth_joints

# Per-joint ranges of fixtures/robotcali/robotcali_120.csv, deg: the narrow region.
NARROW_MIN_DEG = (-89.1, 6.1, -30.8, -15.6, 73.1, -59.7)
NARROW_MAX_DEG = (-50.7, 40.0, -3.2, -14.2, 80.5, -50.8)
N_TRAIN = 120
N_CHECK = 300
PRIORS = ("none", "tolerance")
SEEDS = (0, 1, 2, 3)


def _cell(config: CellConfig, seed: int) -> VirtualCell:
    g, s = config.geometry, config.sim
    return VirtualCell(
        SimSettings(
            seed=seed, robot=config.robot, anchor_mm=g.anchor_mm, hook_mm=g.hook_mm,
            cable_zero_mm=g.cable_zero_mm, length_noise_mm=s.length_noise_mm,
            joint_resolution_deg=s.joint_resolution_deg,
            flange_resolution_mm=s.flange_resolution_mm,
        )
    )


def _narrow_joints(n: int, rng: np.random.Generator) -> np.ndarray:
    """True joint angles (the readout rounds them to the cell's resolution)."""
    return rng.uniform(NARROW_MIN_DEG, NARROW_MAX_DEG, (n, 6))


def _measured(cell: VirtualCell, joints_deg: np.ndarray, rng: np.random.Generator) -> PoseData:
    """Poses as the station reads them: rounded joints and flange, noisy lengths."""
    exact = cell.fresh_poses(joints_deg)
    noise = rng.normal(0.0, cell.settings.length_noise_mm, exact.n_poses)
    return PoseData(exact.joints_deg, exact.length_mm + noise, exact.cartesian_mm,
                    source="virtual cell, narrow poses")


def run_case(config: CellConfig, seed: int, log: Callable[[str], None] | None = None,
             keep: dict[str, Any] | None = None) -> list[dict[str, Any]]:
    """Rows (one per model and prior) for one virtual cell. `keep` given: it receives the
    wide poses ("wide": PoseData with true lengths) and the calibrations ((model, prior))."""
    cell = _cell(config, seed)
    rng = np.random.default_rng(seed + 104729)
    train = _measured(cell, _narrow_joints(N_TRAIN, rng), rng)
    wide_joints = truth_joints(config.plan_settings(seed=seed), N_CHECK, rng)
    narrow_joints = _narrow_joints(N_CHECK, rng)
    checks = {
        "wide": (cell.fresh_poses(wide_joints), cell.truth.hook_position_mm(wide_joints)),
        "narrow": (cell.fresh_poses(narrow_joints), cell.truth.hook_position_mm(narrow_joints)),
    }
    if keep is not None:
        keep["wide"] = checks["wide"][0]
    rows = []
    for model in MODELS:
        for prior in PRIORS:
            if log:
                log(f"seed {seed}: {model}, --prior {prior} ...")
            settings = Settings(model=model, cv_folds=0, seed=seed, robot=config.robot,
                                hook_mm=config.geometry.hook_mm, prior=prior,
                                geometry_sigma=GeometrySigma.from_geometry(config.geometry))
            cal = calibrate(train, settings)
            if keep is not None:
                keep[(model, prior)] = cal
            row: dict[str, Any] = {"seed": seed, "model": model, "prior": prior,
                                   "in_sample_rmse_mm": cal.metrics["after"]["rmse_mm"]}
            for name, (poses, hook) in checks.items():
                figures = truth_check(cal, poses, hook)
                row[name] = {
                    "length_rmse_mm": {"calibrated": figures["calibrated"]["rmse_mm"],
                                       "nominal": figures["nominal"]["rmse_mm"]},
                    "position_3d_rmse_mm": {
                        k: v["rmse_mm"] for k, v in position_3d_mm(cal, poses, hook).items()
                    },
                }
            assert cal.envelope is not None
            row["wide_outside_envelope"] = int(np.sum(~cal.envelope.contains(wide_joints)))
            row["narrow_outside_envelope"] = int(np.sum(~cal.envelope.contains(narrow_joints)))
            rows.append(row)
    return rows


def run_extrapolation(seeds: Sequence[int] = SEEDS, config: CellConfig | None = None,
                      log: Callable[[str], None] | None = None,
                      keep: dict[str, Any] | None = None) -> dict[str, Any]:
    """{config, seeds, n_train, n_check, rows, summary}: see the module docstring. `keep`:
    the first seed's wide poses and calibrations (see `run_case`)."""
    config = config or load_config(None)
    rows = []
    for k, seed in enumerate(seeds):
        rows += run_case(config, seed, log, keep if k == 0 else None)
    return {
        "config": Path(config.path).name if config.path else "defaults",
        "seeds": list(seeds),
        "n_train": N_TRAIN,
        "n_check": N_CHECK,
        "narrow_min_deg": list(NARROW_MIN_DEG),
        "narrow_max_deg": list(NARROW_MAX_DEG),
        "rows": rows,
        "summary": summarise(rows),
    }


def write_kept(keep: dict[str, Any], out_dir: Path) -> tuple[Path, list[Path]]:
    """The poses and calibrations `run_case` kept, written into `out_dir` for `station
    evaluate`: (the wide poses' CSV with their true lengths, each calibration's JSON)."""
    wide = out_dir / "extrapolation-wide-poses.csv"
    write_csv(keep["wide"], wide)
    written = []
    for key, cal in keep.items():
        if key != "wide":
            model, prior = key
            path = out_dir / f"extrapolation-{model}-{prior}.json"
            cal.write(path)
            written.append(path)
    return wide, written


def summarise(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Median over seeds per (model, prior) of every figure."""
    out = []
    for model in MODELS:
        for prior in PRIORS:
            group = [r for r in rows if r["model"] == model and r["prior"] == prior]
            if not group:
                continue

            def median(get: Callable[[dict], float], rows: list = group) -> float:
                return float(np.median([get(r) for r in rows]))

            entry: dict[str, Any] = {"model": model, "prior": prior, "n_seeds": len(group)}
            for where in ("wide", "narrow"):
                for figure in ("length_rmse_mm", "position_3d_rmse_mm"):
                    for which in ("calibrated", "nominal"):
                        entry[f"{where}_{figure}_{which}"] = median(
                            lambda r, w=where, f=figure, c=which: r[w][f][c])
            entry["wide_outside_envelope"] = median(lambda r: r["wide_outside_envelope"])
            out.append(entry)
    return out


def format_markdown(doc: dict[str, Any]) -> str:
    """The summary table (medians over seeds) and one line per seed."""
    lines = [
        "# Extrapolation: calibrated on narrow poses, checked on wide ones",
        "",
        f"Virtual cells (seeds {', '.join(map(str, doc['seeds']))}; config {doc['config']}): "
        f"{doc['n_train']} training poses in RobotCali's joint ranges, checked on "
        f"{doc['n_check']} wide poses (reachable workspace within the cable range) and "
        f"{doc['n_check']} narrow ones. ukf-slm; medians over seeds; mm.",
        "",
        "| model | prior | wide length RMSE | wide 3D RMSE | narrow length RMSE | "
        "narrow 3D RMSE | wide poses outside envelope |",
        "|---|---|---:|---:|---:|---:|---:|",
    ]
    for e in doc["summary"]:
        lines.append(
            f"| {e['model']} | {e['prior']} "
            f"| {e['wide_length_rmse_mm_calibrated']:.3f} "
            f"(nominal {e['wide_length_rmse_mm_nominal']:.3f}) "
            f"| {e['wide_position_3d_rmse_mm_calibrated']:.3f} "
            f"(nominal {e['wide_position_3d_rmse_mm_nominal']:.3f}) "
            f"| {e['narrow_length_rmse_mm_calibrated']:.3f} "
            f"(nominal {e['narrow_length_rmse_mm_nominal']:.3f}) "
            f"| {e['narrow_position_3d_rmse_mm_calibrated']:.3f} "
            f"(nominal {e['narrow_position_3d_rmse_mm_nominal']:.3f}) "
            f"| {e['wide_outside_envelope']:.0f} of {doc['n_check']} |"
        )
    lines += ["", "Per seed (wide poses: length RMSE / aligned 3D RMSE, mm):", ""]
    for r in doc["rows"]:
        w = r["wide"]
        lines.append(
            f"- seed {r['seed']} {r['model']} --prior {r['prior']}: "
            f"{w['length_rmse_mm']['calibrated']:.3f} / "
            f"{w['position_3d_rmse_mm']['calibrated']:.3f} "
            f"(nominal {w['length_rmse_mm']['nominal']:.3f} / "
            f"{w['position_3d_rmse_mm']['nominal']:.3f}), in-sample {r['in_sample_rmse_mm']:.4f}"
        )
    return "\n".join(lines) + "\n"
