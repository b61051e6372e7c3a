"""The whole calibration on one cell: plan, collect, identify, certify (`station run`).

`run_pipeline` makes a D-optimal plan for the cell, collects it unattended into
DIR/session.h5 (`station.run.collection`), identifies with both cable models
(DIR/calibration-joints.json, DIR/calibration-cartesian.json) from the geometry the
session records (`station.run.geometry`), writes the certificate of the cartesian one,
and on the virtual cell checks both against the cell's hidden truth on fresh poses
(DIR/run-summary.json); with `validate_poses`, a validation run of one calibration follows
(station.validate.evaluation: DIR/validation.json, DIR/validation.h5). Lines for the operator go to
`report`; the collection's events to `subscribers`.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from station.config.cell import CellConfig
from station.errors import StationError
from station.inputs.progress import StageProgress
from station.model.measurement import DEFAULT_MODEL
from station.model.report import terms_line
from station.plan.design import PlanSettings, estimate_robot_time, write_plan
from station.run.certify import certify_reported, checked_registry
from station.run.collection import (
    CollectOutcome,
    CollectRequest,
    SimRequest,
    Subscriber,
    collect_session,
)
from station.run.identify import IdentifyRequest, identify_session
from station.run.plan import PlanRequest, cell_plan
from station.run.validate import validate_run_calibration
from station.sim.truth_check import truth_check, truth_joints

if TYPE_CHECKING:
    from station.certificate.certify import Issued
    from station.registry import RegistryLocation

MODELS = ("joints", "cartesian")


@dataclass(frozen=True)
class PipelineRequest:
    """What `station run` was asked for (its options)."""

    cell: CellConfig
    sim: SimRequest = field(default_factory=SimRequest)
    n_poses: int = 120
    truth_poses: int = 300
    method: str = "ukf-slm"
    cv_folds: int = 10
    reference_every: int | None = None  # visit the first pose again after every N poses
    validate_poses: int = 0  # > 0: a validation run of this many fresh poses (run.validate)
    validate_model: str = DEFAULT_MODEL  # the calibration the validation applies
    registry: RegistryLocation | str | None = None  # None: STATION_REGISTRY, the cell's
    operator: str = ""  # who ran it (overrides the cell's [identity] operator)
    terms: str | tuple[str, ...] = "auto"  # --terms (station.model.terms)


@dataclass
class PipelineResult:
    """What the pipeline made; `complete` False: the collection stopped (resumable)."""

    out: Path
    seed: int
    collect: CollectOutcome | None = None
    calibrations: dict[str, Any] = field(default_factory=dict)  # model -> Calibration
    truth: dict[str, Any] = field(default_factory=dict)
    summary: dict[str, Any] = field(default_factory=dict)
    certificate: Issued | None = None  # None: not written

    @property
    def exit_code(self) -> int:
        """As `station certify`'s: 0 for a PASS certificate, 1 otherwise (a stopped
        collection, a FAIL or INCOMPLETE verdict, a certificate that could not be written)."""
        return 0 if self.certificate is not None and self.certificate.exit_code == 0 else 1

    @property
    def complete(self) -> bool:
        return self.collect is not None and self.collect.complete

    @property
    def session_path(self) -> Path:
        return self.out / "session.h5"


def run_pipeline(request: PipelineRequest, out: Path, *, report: Callable[[str], None] = print,
                 subscribers: Sequence[Subscriber] = ()) -> PipelineResult:
    """Plan, collect, identify, certify, check against the truth (module docstring)."""
    config = request.cell
    seed = config.sim.seed if request.sim.seed is None else int(request.sim.seed)
    result = PipelineResult(Path(out), seed)
    session_path = result.session_path
    if session_path.exists():
        raise StationError(f"{session_path}: already exists; choose another --out")
    registry = checked_registry(request.registry, request.cell)  # before the cell starts
    try:
        result.out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StationError(f"{out}: cannot create the output directory ({exc})") from None
    started = time.monotonic()
    with StageProgress("planning", say=report) as progress:
        planned = cell_plan(config, PlanRequest(n_poses=request.n_poses, seed=seed,
                                                reference_every=request.reference_every),
                            progress=progress)
    plan, plan_joints = planned.plan, planned.joints_deg
    write_plan(plan_joints, result.out / "plan.csv")
    report(f"plan: {len(plan_joints)} poses, condition number {plan.condition_number:.1f} "
           f"(random plan of the same size: {plan.random_condition_number:.1f}) "
           f"-> {result.out / 'plan.csv'}")

    sim = SimRequest(seed=seed, faults=request.sim.faults, time_scale=request.sim.time_scale)
    outcome = collect_session(
        CollectRequest(cell=config, plan_joints_deg=plan_joints,
                       plan_file=str(result.out / "plan.csv"), sim=sim,
                       operator=request.operator), session_path, subscribers)
    result.collect = outcome
    s = outcome.summary
    report(f"collect: {len(s.accepted)} poses stored, {len(s.skipped)} skipped, "
           f"{s.rejected} attempts rejected, {s.elapsed_s:.1f} s -> {session_path}")
    if not outcome.complete:
        return result

    settings_used = _identify_and_check(request, result, planned.settings, report)
    validation = None
    if request.validate_poses:
        validation = _validate(request, result, sim, report, subscribers)
    with StageProgress("certify", "writing the certificate", say=report) as beat:
        result.certificate = certify_reported(
            session_path, result.calibrations["cartesian"], settings_used["cartesian"],
            result.out, report=beat.until(report),
            validation_session=result.out / "validation.h5"
            if validation and request.validate_model == "cartesian" else None,
            registry=registry, progress=lambda text: beat("certify", text))
    truth = result.truth
    for line in truth_lines(truth):
        report(line)
    result.summary = {
        "seed": seed,
        "faults": outcome.config.sim.faults if outcome.config.sim else "",
        "plan": {"n_poses": plan.n_poses, "condition_number": plan.condition_number,
                 "random_condition_number": plan.random_condition_number},
        "collect": {"accepted": len(s.accepted), "skipped": len(s.skipped),
                    "rejected_attempts": s.rejected, "elapsed_s": s.elapsed_s},
        "collection": stop_and_go_time(plan_joints, planned.settings, config, s.elapsed_s,
                                       outcome.config.sim.time_scale
                                       if outcome.config.sim else 1.0),
        "truth_check": truth,
        "elapsed_s": time.monotonic() - started,
    }
    if validation is not None:
        result.summary["validation"] = validation
    summary_path = result.out / "run-summary.json"
    summary_path.write_text(json.dumps(result.summary, indent=2) + "\n", encoding="utf-8")
    report(f"done in {result.summary['elapsed_s']:.1f} s -> {summary_path}")
    return result


def stop_and_go_time(plan_joints: np.ndarray, plan_settings: PlanSettings, config: CellConfig,
                     elapsed_s: float, time_scale: float) -> dict[str, Any]:
    """run-summary.json `collection` of a stop-and-go run: robot_time_s the plan's robot
    time at the cell's [collect] settings (`station.plan.design.estimate_robot_time`: the
    moves, settling and sampling at time scale 1); `elapsed_scaled_s` the collection's
    elapsed time over the time scale (an upper bound: the station's own overhead per pose
    does not scale)."""
    estimate = estimate_robot_time(plan_joints, plan_settings, config.collect_settings())
    return {"mode": "stop-and-go", "robot_time_s": float(estimate.total_s),
            "robot_time_source": "estimated from the plan (station.plan.motion)",
            "elapsed_scaled_s": float(elapsed_s) / float(time_scale)}


def _identify_and_check(request: PipelineRequest, result: PipelineResult,
                        plan_settings: PlanSettings,
                        report: Callable[[str], None]) -> dict[str, Any]:
    """Identify the session with both models (DIR/calibration-MODEL.json) and check each
    against the virtual cell's truth on fresh poses of its reachable workspace
    (`result.calibrations`, `result.truth`); returns the settings each was made with."""
    cell = result.collect.cell
    rng = np.random.default_rng(result.seed + 7919)
    fresh_joints = truth_joints(plan_settings, request.truth_poses, rng)
    fresh = cell.fresh_poses(fresh_joints)
    true_hook_mm = cell.settled_truth.hook_position_mm(fresh_joints)  # warm, from below
    result.truth = {"n_poses": int(fresh.n_poses)}
    settings_used = {}
    for model in MODELS:
        path = result.out / f"calibration-{model}.json"
        with StageProgress(f"identify {model}", "fitting", say=report) as beat:
            identified = identify_session(result.session_path, IdentifyRequest(
                method=request.method, model=model, cv_folds=request.cv_folds,
                seed=result.seed, terms=request.terms), out=path,
                progress=lambda text, fraction=None: beat("identify", text))
        if not settings_used:
            report(f"geometry: {identified.geometry.describe()}")
        cal = identified.calibration
        result.calibrations[model] = cal
        settings_used[model] = identified.settings
        result.truth[model] = truth_check(cal, fresh, true_hook_mm)
        cv = cal.metrics.get("cv") or {}
        report(f"identify {model:9s}: in-sample RMSE {cal.metrics['after']['rmse_mm']:.4f} mm, "
               f"CV {cv.get('rmse_mm', float('nan')):.4f} mm, condition number "
               f"{cal.condition_number:.3g} -> {path}")
        report(f"  terms: {terms_line(cal.report.terms or {})}")
        report(f"  adequacy: {(cal.report.adequacy or {})['message']}")
    return settings_used


def truth_lines(truth: dict[str, Any]) -> list[str]:
    """The truth check told for the run's report: per model, the calibrated and nominal
    cable-length errors and the aligned 3D hook position error, mm."""
    lines = [f"truth check on {truth['n_poses']} fresh poses of the same cell (true lengths, "
             f"mm):",
             f"  {'model':10s} {'calibrated RMSE':>16s} {'max':>8s} {'nominal RMSE':>13s} "
             f"{'max':>8s}"]
    for model in MODELS:
        a, b = truth[model]["calibrated"], truth[model]["nominal"]
        lines.append(f"  {model:10s} {a['rmse_mm']:16.4f} {a['max_mm']:8.4f} "
                     f"{b['rmse_mm']:13.4f} {b['max_mm']:8.4f}")
    lines.append("  aligned 3D hook position error (mm): " + "; ".join(
        f"{m} calibrated {truth[m]['position_3d_mm']['calibrated']['rmse_mm']:.4f} RMSE, "
        f"nominal {truth[m]['position_3d_mm']['nominal']['rmse_mm']:.4f}" for m in MODELS))
    return lines


def _validate(request: PipelineRequest, result: PipelineResult, sim: SimRequest,
              report: Callable[[str], None], subscribers: Sequence[Subscriber]
              ) -> dict[str, Any]:
    """The validation run of one of the calibrations just made (station.validate.evaluation)."""
    return validate_run_calibration(
        result.out, request.validate_model, request.cell, sim, request.validate_poses,
        result.seed, report=report, subscribers=subscribers)
