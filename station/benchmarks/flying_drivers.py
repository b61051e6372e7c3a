"""A flight through the drivers against the in-process one, per seed, on one cell.

For each seed: `station collect --flying S --sim` (`run.flying_collection`: the virtual
cell's fakes in their own process, read over the pty, HTTP and UDP in real time), then
its identification (`run.flying_identify`, as `station identify F.h5` with the cell's
reading noise given, as `station run --sim --flying` gives it) and the same truth check
as `station run --sim --flying` (300 fresh poses of the cell, the aligned 3D hook
error); beside it the in-process flight on the same seed (`FlyingRequest.in_process`:
the streams made from the truth with the bus's timing, as `station run --sim --flying`
made them before it flew through the drivers). Reported per seed: readings a second of
robot time, the median time from a reading's stamp to its reply's start, the readings
left out for a late reply (collect) and as sampled after their stamps (identify), the
aligned 3D error of both, the offset and lag found against the truth, and whether the
robust fit warned of blocks of consecutive outliers. The machine's load average is
recorded at the start of each flight: the flight runs in real time and shares the
machine.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from station.benchmarks.flying import flying
from station.config.cell import CellConfig, load_config
from station.run.flying.collection import FlyingCollectRequest, collect_flying_cell
from station.run.flying.identify import FlyingFit, identify_flying
from station.run.sim_cell import sim_settings
from station.sim.cell import VirtualCell
from station.sim.truth_check import truth_check, truth_joints

TRUTH_POSES = 300


def drivers_flight(config: CellConfig, seed: int, seconds: float, out: Path,
                   log: Callable[[str], None] = lambda _: None) -> dict[str, Any]:
    """One flight through the drivers, identified and checked (module docstring)."""

    out.mkdir(parents=True, exist_ok=True)
    load = os.getloadavg()[0]
    result = collect_flying_cell(FlyingCollectRequest(config, seconds, sim_seed=seed,
                                                      sim=True), out / "F.h5", report=log)
    identified = identify_flying(out / "F.h5", config, FlyingFit(
        cv_folds=0, seed=seed, sensor_sigma_mm=config.sim.length_noise_mm), report=log)
    calibration, found = identified.calibration, identified.timing
    truth = VirtualCell(sim_settings(config, seed=seed))  # the same seed, no fakes started
    plan_settings = config.plan_settings(n=120, seed=seed)
    fresh_joints = truth_joints(plan_settings, TRUTH_POSES, np.random.default_rng(seed + 7919))
    checked = truth_check(calibration, truth.fresh_poses(fresh_joints),
                          truth.settled_truth.hook_position_mm(fresh_joints))
    collected, true = result["collected"], result["truth"]
    return {"seed": seed, "load_average": load, "robot_time_s": collected["robot_time_s"],
            "readings": collected["readings"],
            "readings_per_s": collected["readings"] / collected["robot_time_s"],
            "read_ms": collected["read_ms"], "late_replies": collected["late_replies"],
            "late_samples": found.readings_late,
            "aligned_3d_mm": checked["position_3d_mm"]["calibrated"]["rmse_mm"],
            "offset_ms": found.offset_ms, "true_offset_ms": true["offset_ms"],
            "lag_ms": found.lag_ms, "true_lag_ms": true["lag_ms"],
            "outlier_blocks": len(calibration.report.outlier_blocks or []),
            "after_rmse_mm": calibration.metrics["after"]["rmse_mm"]}


def in_process_flight(config: CellConfig, seed: int, seconds: float, out: Path
                      ) -> dict[str, Any]:
    """The in-process flight on the same seed (`station.benchmarks.flying.flying`)."""

    return flying(config, seed, seconds, out)


def run_drivers_bench(seeds: tuple[int, ...], seconds: float = 30.0, config: str | None = None,
                      *, log: Callable[[str], None] = lambda _: None) -> list[dict[str, Any]]:
    cell = load_config(config)
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-flying-drivers-") as tmp:
        for seed in seeds:
            log(f"seed {seed}: flying {seconds:g} s through the drivers ...")
            row = drivers_flight(cell, seed, seconds, Path(tmp) / f"d{seed}")
            log(f"seed {seed}: flying {seconds:g} s in-process ...")
            row["in_process_aligned_3d_mm"] = in_process_flight(
                cell, seed, seconds, Path(tmp) / f"i{seed}")["aligned_3d_mm"]
            rows.append(row)
            log(format_row(row))
    return rows


def format_row(r: dict[str, Any]) -> str:
    lag_error = abs(r["lag_ms"] - r["true_lag_ms"]) / r["true_lag_ms"]
    return (f"| {r['seed']} | {r['load_average']:.1f} | {r['robot_time_s']:.1f} | "
            f"{r['readings_per_s']:.0f} | {r['read_ms']:.2f} | {r['late_replies']} | "
            f"{r.get('late_samples', 0)} | "
            f"{r['aligned_3d_mm']:.4f} | {r['in_process_aligned_3d_mm']:.4f} | "
            f"{r['aligned_3d_mm'] / r['in_process_aligned_3d_mm']:.2f} | "
            f"{r['offset_ms'] - r['true_offset_ms']:+.3f} | {100 * lag_error:.0f} % | "
            f"{r['outlier_blocks']} |")


HEADER = ("| seed | load | robot time s | readings/s | read ms | late | late samples | "
          "aligned 3D mm | in-process mm | ratio | offset error ms | lag error | "
          "outlier blocks |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|")


def format_markdown(rows: list[dict[str, Any]]) -> str:
    return "\n".join([HEADER, *(format_row(r) for r in rows)])
