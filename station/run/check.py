"""A drift check's run: measure the reference poses of the current calibration, compare,
write CHECK.json and record the check in the history (`station check`, the TUI).

The calibration is the robot's current one in the registry (station.registry.store: its
latest PASS certificate, or the one --make-current chose), and the check says which entry
that is. A calibration file given instead (--cal) must be that same calibration when the
robot has a current one (`require_same_calibration`: both digests named otherwise), so
the history never records a verdict on a calibration the robot is not using.

`run_check` does it all. On devices already open (`CheckRequest.given`: the TUI's setup
connected them) it collects with those instead of opening the cell's; `on_run` hands the
front end the `CollectionRun` so that it can watch, pause or stop it. The steps, for a
front end that shows them one by one: `prepare_check` (the calibration, its thresholds
and reference poses), the collection, `finish_check` (compare, CHECK.json, the registry
entry).
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station.check.compare import Thresholds, choose_reference_poses, compare, thresholds
from station.config.cell import CellConfig
from station.errors import StationError
from station.inputs.files import check_output_file
from station.inputs.kinds import FLYING_CALIBRATION_NOT_CURRENT, is_flying_calibration
from station.inputs.outputs import archive, archived_line, refuse_existing
from station.model.calibration import Calibration, read_calibration
from station.model.digest import check_same_robot, require_same_calibration, sha256_file
from station.registry import Registry, resolve
from station.registry.records import check_record
from station.run.collection import (
    CollectionRun,
    CollectRequest,
    OpenCell,
    SimRequest,
    Subscriber,
    collect_session,
)
from station.session import read_session  # h5py: the collection's writer loads it anyway


@dataclass(frozen=True)
class CheckRequest:
    """What `station check` was asked for. `sim` None: the configured (real) cell."""

    cell: CellConfig
    calibration_path: Path | None = None  # None: the registry's current calibration
    sim: SimRequest | None = None
    n_poses: int = 10
    registry: str | None = None
    other_robot: bool = False
    force: bool = False  # archive an existing CHECK.json and its session (records)
    operator: str = ""  # overrides the cell's [identity] operator
    given: OpenCell | None = None  # devices already open (the TUI's)


def _calibration(request: CheckRequest, registry: Registry
                 ) -> tuple[Calibration, Path, dict[str, Any] | None]:
    """The calibration to check, its file, and the registry entry of the robot's current
    calibration (None when it has none)."""
    serial = request.cell.identity.robot_serial
    entry = registry.current(serial)
    if request.calibration_path is not None:
        calibration = read_calibration(request.calibration_path)  # exit 2 when edited
        if entry is not None:
            require_same_calibration(
                calibration.digests, entry["calibration_digest"],
                used_what=f"--cal {request.calibration_path} is calibration",
                certified_what=f"the current calibration of robot {serial or '(no serial)'} "
                f"(registry entry {entry['id']}, {entry['certificate_id']}) is",
                advice=FLYING_CALIBRATION_NOT_CURRENT if is_flying_calibration(calibration)
                else "check the current one (leave out --cal), or choose this one's "
                "certificate with station history --make-current ID")
        return calibration, Path(request.calibration_path), entry
    if entry is None:
        raise StationError(f"registry {registry.location.shown}: no current calibration of "
                           f"robot {serial or '(no serial)'} (no PASS certificate, none chosen "
                           "with station history --make-current ID); give --cal CAL.json")
    path = next((Path(f["path"]) for f in entry["files"] if f["name"] == "calibration.json"),
                None)
    if path is None or not path.is_file():
        raise StationError(f"registry entry {entry['id']}: its calibration.json is not at "
                           f"{path}; give --cal CAL.json")
    calibration = read_calibration(path)
    require_same_calibration(
        calibration.digests, entry["calibration_digest"],
        used_what=f"{path} is calibration",
        certified_what=f"registry entry {entry['id']} ({entry['certificate_id']}) recorded",
        advice="the file was replaced after it was recorded; give --cal CAL.json")
    return calibration, path, entry


def check_outputs(out_json: Path, session_path: Path, force: bool = False) -> None:
    """CHECK.json and its session (records) can be written, and do not exist unless
    `force` (then they are archived when the check starts): before any device starts."""
    for path, what in ((out_json, "check JSON"), (session_path, "check session")):
        check_output_file(path, what)
    refuse_existing([out_json, session_path], "drift check", force=force, record=True)


@dataclass(frozen=True)
class PreparedCheck:
    """A check ready to collect: the calibration and where it came from, its digest, the
    thresholds, the reference poses (stored with the calibration, or chosen now)."""

    calibration: Calibration
    calibration_path: Path
    digest: str
    limits: Thresholds
    poses_deg: np.ndarray
    poses_stored: bool
    robot_check: dict[str, Any]
    current: dict[str, Any] | None = None  # the registry entry of the robot's current one

    def describe(self, session_path: Path) -> str:
        how = "stored" if self.poses_stored else "chosen now, stored"
        return (f"check: {self.poses_deg.shape[0]} reference poses of calibration "
                f"{self.digest[:12]} ({how}) -> {session_path}")


def check_session_path(out_json: Path) -> Path:
    """The check's session: next to CHECK.json, OUT.h5."""
    return out_json.with_suffix(".h5")


def prepare_check(request: CheckRequest, registry: Registry) -> PreparedCheck:
    """The calibration to check (the registry's current one, or a given file that must be
    it), the robot check, the thresholds and the reference poses (chosen once per
    calibration, stored)."""
    cell = request.cell
    calibration, cal_path, current = _calibration(request, registry)
    robot_check = check_same_robot(calibration.robot_serial, cell.identity.robot_serial,
                                   other_robot=request.other_robot, target="cell")
    digest = calibration.digest
    limits = thresholds(calibration, cell.check.watch_mm, cell.check.recalibrate_mm)
    stored = registry.reference_poses(digest)
    poses = stored if stored is not None and stored.shape[0] == request.n_poses else None
    if poses is None:
        poses = choose_reference_poses(calibration, request.n_poses)
        if stored is None:
            poses = registry.save_reference_poses(digest, poses)
    return PreparedCheck(calibration, cal_path, digest, limits, poses, stored is not None,
                         robot_check, current)


def check_source(prepared: PreparedCheck) -> dict[str, Any]:
    """What the check session records its poses are for."""
    return {"kind": "drift-check", "calibration_digest": prepared.digest}


def _report_prepared(prepared: PreparedCheck, report: Callable[[str], object]) -> None:
    """The calibration's digest warning and the registry entry the check is of."""
    if prepared.calibration.digest_warning:
        report(prepared.calibration.digest_warning)
    current = prepared.current
    if current is not None:
        report(f"check: calibration of registry entry {current['id']} "
               f"({current['certificate_id']}, recorded {current['recorded_utc']}), the "
               f"current calibration of robot {current['robot_serial'] or '(no serial)'}")


def finish_check(prepared: PreparedCheck, request: CheckRequest, registry: Registry,
                 session_path: Path, out_json: Path, sim_json: dict[str, Any] | None
                 ) -> dict[str, Any]:
    """Compare the measured reference poses, write CHECK.json, record the check; its
    content (with `registry_entry` and `registry`)."""
    cell, calibration, poses = request.cell, prepared.calibration, prepared.poses_deg
    session = read_session(session_path)
    if session.n_poses == 0:
        raise StationError(f"{session_path}: no reference pose could be measured (all "
                           "skipped)")
    figures = compare(calibration, session.pose_data(), prepared.limits)
    time_span = [float(np.nanmin(session.poses.t_start_s)),
                 float(np.nanmax(session.poses.t_end_s))]
    doc: dict[str, Any] = {
        "format": "station-check",
        "version": 1,
        "written_utc": dt.datetime.now(dt.UTC).isoformat(timespec="seconds")
        .replace("+00:00", "Z"),
        **figures,
        "n_planned": int(poses.shape[0]),
        "robot_serial": cell.identity.robot_serial or calibration.robot_serial,
        "calibration_digest": prepared.digest,
        "calibration_file": str(prepared.calibration_path),
        "registry_current_entry": None if prepared.current is None else prepared.current["id"],
        "robot_check": prepared.robot_check,
        "session_path": str(session_path),
        "session_sha256": sha256_file(session_path),
        "measured_utc": dt.datetime.fromtimestamp(time_span[0], dt.UTC)
        .isoformat(timespec="seconds").replace("+00:00", "Z"),
        "sim": sim_json,
        "reference_joints_deg": np.asarray(poses).tolist(),
    }
    out_json.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    try:
        doc["registry_entry"] = registry.record(*check_record(doc, calibration, out_json,
                                                              session_path))
    except StationError as exc:
        raise StationError(f"check written to {out_json} but NOT recorded in the history: "
                           f"{exc}") from None
    doc["registry"] = registry.location.shown
    return doc


def run_check(request: CheckRequest, out_json: Path, *,
              report: Callable[[str], object] = print,
              subscribers: Sequence[Subscriber] = (),
              on_run: Callable[[CollectionRun], None] | None = None) -> dict[str, Any]:
    """Measure the reference poses into OUT.h5 (next to `out_json`; the robot moves
    unattended), compare, write CHECK.json, record the check in the registry; returns
    CHECK.json's content. The devices are `request.given`'s when given (they stay open),
    else the cell's (or the virtual cell's), opened and closed here. on_run(run): called
    with the `CollectionRun` before it runs. A check that stopped is not recorded."""
    cell = request.cell
    session_path = check_session_path(out_json)
    check_outputs(out_json, session_path, request.force)
    location = resolve(request.registry, config_url=cell.registry.url,
                       password_env=cell.registry.password_env)
    with Registry.open(location) as registry:
        prepared = prepare_check(request, registry)
        _report_prepared(prepared, report)
        archived = archive([out_json, session_path]) if request.force else []
        if archived:
            report(archived_line(archived, "check"))
        report(prepared.describe(session_path))
        outcome = collect_session(
            CollectRequest(cell=cell, plan_joints_deg=prepared.poses_deg, sim=request.sim,
                           operator=request.operator, purpose="check",
                           source=check_source(prepared), given=request.given),
            session_path, subscribers, on_run)
        if not outcome.complete:
            raise StationError(f"{session_path}: the check stopped "
                               f"({outcome.summary.stop_reason}); run it again")
        sim_json = None if outcome.config.sim is None else outcome.config.sim.to_json()
        return finish_check(prepared, request, registry, session_path, out_json, sim_json)
