"""A validation run: fresh poses inside the calibration's envelope, compensated and not,
collected into a validation session and evaluated into V.json (`station validate`, the
TUI's validation screen on the devices its setup opened, and `station run --validate N`
all run `run_validation`)."""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from station.compensate.calibration_file import load_calibration
from station.config.cell import CellConfig
from station.config.session import SimRun
from station.errors import StationError
from station.inputs.files import check_output_file
from station.inputs.outputs import archive, archived_line, refuse_existing
from station.model.digest import check_same_robot, sha256_file
from station.run.collection import (
    CollectionRun,
    CollectRequest,
    OpenCell,
    SimRequest,
    Subscriber,
    collect_session,
)
from station.session import read_session  # h5py: the collection's writer loads it anyway
from station.validate.evaluation import (
    ValidationPlan,
    choose_poses,
    evaluate,
    format_report,
    session_measurements,
    truth_errors,
)

if TYPE_CHECKING:
    from station.sim.truth import CellTruth


@dataclass(frozen=True)
class ValidationRequest:
    """What `station validate` was asked for. `sim` None: the configured (real) cell."""

    calibration: Path
    cell: CellConfig
    sim: SimRequest | None = None
    n_poses: int = 30
    seed: int | None = None  # pose choice (default: the virtual cell's seed, else 0)
    other_robot: bool = False
    operator: str = ""  # overrides the cell's [identity] operator
    given: OpenCell | None = None  # devices already open (the TUI's)
    force: bool = False  # archive an existing V.json and V.h5 (records) first


def check_outputs(out_json: Path, session_path: Path, force: bool = False) -> None:
    """V.json and V.h5 can be written (folder there, writable, not a folder) and do not
    exist unless `force`: before any device starts."""
    if out_json.resolve() == session_path.resolve():
        raise StationError(f"--out and --session are the same file ({out_json})")
    check_output_file(out_json, "validation JSON")
    check_output_file(session_path, "validation session")
    refuse_existing([out_json, session_path], "validation", force=force, record=True)


@dataclass(frozen=True)
class PreparedValidation:
    """A validation ready to collect: the calibration's identity, the robot check, the plan."""

    identity: dict[str, Any]
    robot_check: dict[str, Any]
    plan: ValidationPlan
    seed: int
    has_envelope: bool
    warning: str = ""  # the calibration's digest warning ("" when its digest checked)

    def describe(self, session_path: Path) -> str:
        p = self.plan
        return (f"validation: {p.n_poses} fresh poses inside the calibration's envelope, "
                f"{len(p.repeat)} of them visited {p.visits} times more, compensated then "
                f"uncompensated ({2 * p.pass_size} moves) -> {session_path}")


def prepare_validation(request: ValidationRequest) -> PreparedValidation:
    """Load and check the calibration (robot model and serial) and choose the poses;
    StationError before anything moves."""
    cell = request.cell
    calibration, identity = load_calibration(request.calibration, robot=cell.robot)
    robot_check = check_same_robot(identity["robot_serial"], cell.identity.robot_serial,
                                   other_robot=request.other_robot, target="cell")
    seed = request.seed
    if seed is None:
        given = None if request.sim is None else request.sim.seed
        seed = cell.sim.seed if given is None else given
    settings = cell.plan_settings(n=request.n_poses, seed=int(seed))
    plan = choose_poses(calibration, settings, request.n_poses, int(seed), identity["digest"])
    return PreparedValidation(identity, robot_check, plan, int(seed),
                              calibration.envelope is not None, calibration.digest_warning)


def finish_validation(
    prepared: PreparedValidation, session_path: Path, out_json: Path | None, *,
    sim: SimRun | None = None, truth: CellTruth | None = None,
) -> dict[str, Any]:
    """V.json's content from the collected session (written to `out_json` if given).
    sim: the SimRun the session ran on; truth: the virtual cell's CellTruth (or None)."""
    plan = prepared.plan
    session = read_session(session_path)
    figures = evaluate(plan, session_measurements(session, plan))
    doc: dict[str, Any] = {
        "format": "station-validation",
        "version": 1,
        "written_at": dt.datetime.now(dt.UTC).isoformat(),
        "n_poses": figures.pop("n_poses"),
        "calibration_digest": prepared.identity["digest"],
        "calibration": prepared.identity,
        "robot_check": prepared.robot_check,
        "session_path": str(session_path),
        "session_sha256": sha256_file(session_path),
        "seed": prepared.seed,
        "sim": None if sim is None else sim.to_json(),
        "uncompensated": figures["uncompensated"],
        "compensated": figures["compensated"],
        "truth_3d_mm": None if truth is None else truth_errors(truth, plan),
        "envelope": prepared.has_envelope,
        "orientation_note": "the cable measures the hook's distance only; orientation and "
                            "the directions across the cable come from the kinematic model",
        "poses": figures["poses"],
    }
    if out_json is not None:
        out_json.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    return doc


def run_validation(
    request: ValidationRequest,
    out_json: Path,
    session_path: Path,
    *,
    report: Callable[[str], object] = print,
    subscribers: Sequence[Subscriber] = (),
    on_run: Callable[[CollectionRun], None] | None = None,
) -> dict[str, Any]:
    """Choose the poses, collect both passes into `session_path` (the robot moves
    unattended), write V.json to `out_json`; returns its content. on_run: told the
    `CollectionRun` before it starts."""
    check_outputs(out_json, session_path, request.force)
    prepared = prepare_validation(request)
    if prepared.warning:
        report(prepared.warning)
    if request.force and (archived := archive([out_json, session_path])):
        report(archived_line(archived, "validation"))
    report(prepared.describe(session_path))
    outcome = collect_session(
        CollectRequest(cell=request.cell, plan_joints_deg=prepared.plan.joints_deg(),
                       sim=request.sim, operator=request.operator, purpose="validation",
                       source=prepared.plan.to_json(), given=request.given),
        session_path, subscribers, on_run)
    if not outcome.complete:
        raise StationError(f"{session_path}: the validation collection stopped "
                           f"({outcome.summary.stop_reason}); run it again")
    return finish_validation(prepared, session_path, out_json, sim=outcome.config.sim,
                             truth=None if outcome.cell is None else outcome.cell.settled_truth)


def validate_run_calibration(out: Path, model: str, cell: CellConfig, sim: SimRequest | None,
                             n_poses: int, seed: int, *,
                             report: Callable[[str], object] = print,
                             subscribers: Sequence[Subscriber] = ()) -> dict[str, Any]:
    """The validation run of `station run --validate N`: DIR/calibration-<model>.json on the
    cell into DIR/validation.json and DIR/validation.h5, its report lines told; returns
    run-summary.json's `validation` entry (RMSEs in mm)."""
    request = ValidationRequest(calibration=out / f"calibration-{model}.json", cell=cell,
                                sim=sim, n_poses=n_poses, seed=seed)
    doc = run_validation(request, out / "validation.json", out / "validation.h5",
                         report=report, subscribers=subscribers)
    for line in format_report(doc):
        report(line)
    truth = doc["truth_3d_mm"] or {}
    return {"model": model, "path": str(out / "validation.json"),
            **{k: doc[k]["rmse_mm"] for k in ("uncompensated", "compensated")},
            "truth_3d_rmse_mm": {k: truth[k]["rmse_mm"] for k in ("uncompensated", "compensated")}
            if truth else None}
