"""A flying calibration on the virtual cell (`station run --sim --flying SECONDS`).

Plan a flying path (`station.plan.flying`); fly the virtual cell along it into
DIR/flying.h5 through the station's drivers, in real time (the cell's fakes in their own
process: `station.run.flying.collection.fly_through_drivers`, as `station collect --flying
--sim`), or restart a killed flight there; --time-scale paces the validation only.
`in_process` (the benchmarks' reference) makes the streams from the cell's truth instead,
block by block at the time scale (`station.sim.flying`). Then identify the stored
collection (`station.run.flying.identify`: the clock offset, the sensor's lag and the
calibration) into DIR/calibration-cartesian.json, check it against the cell's truth
(DIR/run-summary.json) and, asked for, validate it with a stop-and-go validation run
(`station.run.validate`). No certificate: a certificate's rules are written for
stop-and-go sessions.
"""

from __future__ import annotations

import dataclasses
import json
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station.config.cell import CellConfig
from station.errors import StationError
from station.inputs.progress import StageProgress
from station.plan.flying import DEFAULT_MAX_CABLE_SPEED_MM_S, make_flying_plan, write_path
from station.run.collection import SimRequest
from station.run.flying.collection import fly_through_drivers
from station.run.flying.flight import fly_into
from station.run.flying.identify import MODEL, FlyingFit, identify_flying
from station.run.sim_cell import sim_settings
from station.run.validate import validate_run_calibration
from station.session.streams import read_streams
from station.sim.cell import VirtualCell
from station.sim.flying import draw_timing
from station.sim.truth_check import truth_check, truth_joints


@dataclass(frozen=True)
class FlyingRequest:
    cell: CellConfig
    seconds: float
    seed: int | None = None
    cv_folds: int = 10
    truth_poses: int = 300
    terms: str | tuple[str, ...] = "auto"
    identify_offset: bool = True  # False: the clocks taken as one (the benchmark's flag)
    max_cable_speed_mm_s: float | None = None  # None: the plan's default
    speed_fraction: float | None = None  # the path's joint speed fraction (None: the cell's)
    weigh: bool = True  # each reading weighted by its variance at its cable speed
    time_scale: float | None = None  # the validation's pace and an in-process flight's (None:
    # the cell's [sim] time_scale); a flight through the drivers runs in real time
    in_process: bool = False  # the streams from the cell's truth, not through the drivers
    resume: bool = False  # restart a killed flight in DIR/flying.h5 (station.run.flying.flight)
    validate_poses: int = 0  # > 0: a validation run of the calibration on this many poses


SPEED_BANDS_MM_S = (0.0, 100.0, 200.0, 400.0, 1000.0, float("inf"))


def residual_by_speed(residuals_mm: np.ndarray, speed_mm_s: np.ndarray) -> dict[str, float]:
    """The residual RMS, mm, of the readings in each band of |cable speed| (SPEED_BANDS_MM_S;
    empty bands left out): sampling jitter s_j adds s_j |dL/dt| to a reading's error."""
    out = {}
    speed = np.abs(np.asarray(speed_mm_s, float))
    for low, high in zip(SPEED_BANDS_MM_S[:-1], SPEED_BANDS_MM_S[1:], strict=True):
        rows = (speed >= low) & (speed < high)
        if rows.any():
            out[f"{low:g}-{high:g}"] = float(np.sqrt(np.mean(residuals_mm[rows] ** 2)))
    return out


def earlier_summary(out: Path) -> dict[str, Any]:
    """DIR/run-summary.json of the run a --resume continues ({} when there is none)."""
    path = Path(out) / "run-summary.json"
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    return doc if isinstance(doc, dict) else {}


def run_flying(request: FlyingRequest, out: Path, *, report: Callable[[str], None] = print
               ) -> dict[str, Any]:
    """Plan, fly, store, identify, check (module docstring); returns run-summary.json."""
    config = request.cell
    seed = config.sim.seed if request.seed is None else int(request.seed)
    out = Path(out)
    streams_path = out / "flying.h5"
    if streams_path.exists() and not request.resume:
        raise StationError(f"{streams_path}: already exists; choose another --out, or "
                           f"--resume a killed flight")
    earlier = earlier_summary(out) if request.resume else {}
    if request.validate_poses and (out / "validation.json").exists():
        raise StationError(f"{out / 'validation.json'}: the earlier run's validation is a "
                           f"record and is kept; leave out --validate (or choose another --out)")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StationError(f"{out}: cannot create the output directory ({exc})") from None
    started = time.monotonic()
    max_speed = request.max_cable_speed_mm_s or DEFAULT_MAX_CABLE_SPEED_MM_S
    plan_settings = config.plan_settings(n=120, seed=seed)
    if request.speed_fraction is not None:
        plan_settings = dataclasses.replace(plan_settings, workspace=dataclasses.replace(
            plan_settings.workspace, joint_speed_fraction=request.speed_fraction))
    with StageProgress("planning", say=report) as progress:
        plan = make_flying_plan(plan_settings, request.seconds, max_speed, progress=progress)
    write_path(plan.path, out / "plan-flying.csv")
    report(f"plan: flying path through {plan.n_waypoints} D-optimal poses, "
           f"{plan.path.duration_s:.1f} s (approach {plan.approach_s:.1f} s), cable up to "
           f"{plan.check.max_cable_speed_mm_s:.0f} mm/s (limit {max_speed:g}), clearance "
           f"{plan.check.min_clearance_mm:.0f} mm -> {out / 'plan-flying.csv'}")

    timing_truth = draw_timing(seed, config.sim.egm_rate_hz)
    time_scale = config.sim.time_scale if request.time_scale is None else request.time_scale
    if request.in_process:
        cell = VirtualCell(sim_settings(config, seed=seed))
        flown = fly_into(plan.path, cell, timing_truth, streams_path,
                         config_json=config.to_json(), seed=seed, time_scale=time_scale,
                         resume=request.resume, max_cable_speed_mm_s=max_speed, report=report)
    else:
        flown, flew = fly_through_drivers(plan.path, config, streams_path, seed=seed,
                                          max_cable_speed_mm_s=max_speed,
                                          resume=request.resume, report=report)
        cell = flew if flew is not None else VirtualCell(sim_settings(config, seed=seed))
    robot_time_s = flown.total_robot_time_s
    stored = read_streams(streams_path)
    restarted = f", {flown.restarts} restart(s)" if flown.restarts else ""
    report(f"collect: flying {robot_time_s:.1f} s of robot time{restarted}, "
           f"{stored.stream.time_s.size} EGM samples, {stored.readings.time_s.size} readings "
           f"-> {streams_path}")
    identified = identify_flying(streams_path, config, FlyingFit(
        terms=request.terms, cv_folds=request.cv_folds, seed=seed,
        identify_offset=request.identify_offset, weigh=request.weigh,
        max_cable_speed_mm_s=max_speed, sensor_sigma_mm=config.sim.length_noise_mm),
        stored=stored, report=report)
    calibration, found = identified.calibration, identified.timing
    cal_path = out / f"calibration-{MODEL}.json"
    calibration.write(cal_path)

    rng = np.random.default_rng(seed + 7919)
    fresh_joints = truth_joints(plan_settings, request.truth_poses, rng)
    fresh = cell.fresh_poses(fresh_joints)
    true_hook_mm = cell.settled_truth.hook_position_mm(fresh_joints)
    checked = truth_check(calibration, fresh, true_hook_mm)
    aligned = checked["position_3d_mm"]["calibrated"]["rmse_mm"]
    report(f"identify {MODEL}: in-sample RMSE {calibration.metrics['after']['rmse_mm']:.4f} mm "
           f"-> {cal_path}")
    report(f"truth check on {fresh.n_poses} fresh poses: aligned 3D hook error {aligned:.4f} "
           f"mm (nominal {checked['position_3d_mm']['nominal']['rmse_mm']:.4f}); offset "
           f"{found.offset_ms:.3f} ms (true {timing_truth.offset_ms:.3f}), lag "
           f"{found.lag_ms:.3f} ms (true {timing_truth.lag_ms:.3f})")
    speed = found.pairing.speed_mm_s[found.pairing.rows]
    summary = {
        "seed": seed,
        "in_sample_rmse_mm": calibration.metrics["after"]["rmse_mm"],
        "residual_by_speed": residual_by_speed(calibration.residuals_after_mm, speed),
        "collection": {"mode": "flying", "robot_time_s": robot_time_s,
                       "path_s": plan.flying_s, "approach_s": plan.approach_s,
                       "restarts": flown.restarts, "pieces": len(stored.pieces),
                       "n_waypoints": plan.n_waypoints, "path_check": plan.check.to_json()},
        "plan": {"n_poses": plan.n_waypoints, "condition_number": plan.condition_number},
        "timing": calibration.report.timing,
        "truth": {"timing": {"offset_ms": timing_truth.offset_ms,
                             "lag_ms": timing_truth.lag_ms,
                             "jitter_ms": timing_truth.jitter_ms}},
        "truth_check": {"n_poses": int(fresh.n_poses), MODEL: checked},
        "elapsed_s": time.monotonic() - started,
    }
    if request.validate_poses:
        summary["validation"] = validate_run_calibration(
            out, MODEL, config, SimRequest(seed=seed, time_scale=time_scale),
            request.validate_poses, seed, report=report)
        summary["elapsed_s"] = time.monotonic() - started
    elif earlier.get("validation") is not None:  # a resume keeps what was recorded
        summary["validation"] = earlier["validation"]
        report(f"validation: the earlier run's, kept ({out / 'validation.json'})")
    path = out / "run-summary.json"
    path.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    report(f"done in {summary['elapsed_s']:.1f} s -> {path}")
    return summary
