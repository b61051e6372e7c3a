"""A drift check's run: measure the reference poses of the current calibration, compare,
write CHECK.json and record the check in the history (`station check`, the TUI).

`run_check` does it all. On devices already open (the TUI's setup connected them) it
collects with those instead of opening the cell's; `on_run` hands the front end the
`CollectionRun` so that it can watch, pause or stop it. The steps, for a front end that
shows them one by one: `prepare_check` (the calibration, its thresholds and reference
poses), the collection, `finish_check` (compare, CHECK.json, the registry entry).
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station.check.compare import choose_reference_poses, compare, thresholds
from station.errors import StationError
from station.model.calibration import Calibration


@dataclass(frozen=True)
class CheckRequest:
    """What `station check` was asked for. `sim` None: the configured (real) cell."""

    cell: Any  # station.config.cell.CellConfig
    calibration_path: Path | None = None  # None: the registry's current calibration
    sim: Any = None  # station.run.collection.SimRequest | None
    n_poses: int = 10
    registry: str | None = None
    other_robot: bool = False


def _calibration(request: CheckRequest, registry: Any) -> tuple[Calibration, Path]:
    from station.model.calibration import read_calibration

    if request.calibration_path is not None:
        return read_calibration(request.calibration_path), Path(request.calibration_path)
    serial = request.cell.identity.robot_serial
    entry = registry.current(serial)
    if entry is None:
        raise StationError(f"registry {registry.location.shown}: no calibration of robot "
                           f"{serial or '(no serial)'}; certify one, or give --cal CAL.json")
    path = next((Path(f["path"]) for f in entry["files"] if f["name"] == "calibration.json"),
                None)
    if path is None or not path.is_file():
        raise StationError(f"registry entry {entry['id']}: its calibration.json is not at "
                           f"{path}; give --cal CAL.json")
    return read_calibration(path), path


@dataclass(frozen=True)
class PreparedCheck:
    """A check ready to collect: the calibration and where it came from, its digest, the
    thresholds, the reference poses (stored with the calibration, or chosen now)."""

    calibration: Calibration
    calibration_path: Path
    digest: str
    limits: Any  # station.check.compare.Thresholds
    poses_deg: np.ndarray
    poses_stored: bool
    robot_check: dict[str, Any]

    def describe(self, session_path: Path) -> str:
        how = "stored" if self.poses_stored else "chosen now, stored"
        return (f"check: {self.poses_deg.shape[0]} reference poses of calibration "
                f"{self.digest[:12]} ({how}) -> {session_path}")


def check_session_path(out_json: Path) -> Path:
    """The check's session (next to CHECK.json); StationError if either exists."""
    session_path = out_json.with_suffix(".h5")
    for path in (out_json, session_path):
        if path.exists():
            raise StationError(f"{path}: already exists; choose another --out")
    return session_path


def prepare_check(request: CheckRequest, registry: Any) -> PreparedCheck:
    """The calibration to check (given, or the registry's current one), the robot check,
    the thresholds and the reference poses (chosen once per calibration, stored)."""
    from station.model.digest import check_same_robot

    cell = request.cell
    calibration, cal_path = _calibration(request, registry)
    robot_check = check_same_robot(calibration.robot_serial, cell.identity.robot_serial,
                                   other_robot=request.other_robot, target="cell")
    digest = calibration.digest or calibration.to_json()["digest"]
    limits = thresholds(calibration, cell.check.watch_mm, cell.check.recalibrate_mm)
    stored = registry.reference_poses(digest)
    poses = stored if stored is not None and stored.shape[0] == request.n_poses else None
    if poses is None:
        poses = choose_reference_poses(calibration, request.n_poses)
        if stored is None:
            poses = registry.save_reference_poses(digest, poses)
    return PreparedCheck(calibration, cal_path, digest, limits, poses, stored is not None,
                         robot_check)


def check_source(prepared: PreparedCheck) -> dict[str, Any]:
    """What the check session records its poses are for."""
    return {"kind": "drift-check", "calibration_digest": prepared.digest}


def finish_check(prepared: PreparedCheck, request: CheckRequest, registry: Any,
                 session_path: Path, out_json: Path, sim_json: dict[str, Any] | None
                 ) -> dict[str, Any]:
    """Compare the measured reference poses, write CHECK.json, record the check; its
    content (with `registry_entry` and `registry`)."""
    from station.model.digest import sha256_file
    from station.registry.records import check_record
    from station.session import read_session

    cell, calibration, poses = request.cell, prepared.calibration, prepared.poses_deg
    session = read_session(session_path)
    if session.n_poses == 0:
        raise StationError(f"{session_path}: no reference pose could be measured")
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


def run_check(request: CheckRequest, out_json: Path, *, report: Any = print,
              subscribers: Sequence[Any] = (), devices: Any = None,
              identity: dict[str, Any] | None = None,
              on_run: Callable[[Any], None] | None = None) -> dict[str, Any]:
    """Measure the reference poses into OUT.h5 (next to `out_json`), compare, write
    CHECK.json, record the check in the registry; returns CHECK.json's content.

    devices: the open `station.run.devices.Devices` to measure with (the robot moves
    unattended; `identity` is the session's), else the cell's (or the virtual cell's) are
    opened and closed here. on_run(run): called with the `CollectionRun` before it runs."""
    from station.registry import Registry, resolve

    cell = request.cell
    session_path = check_session_path(out_json)
    location = resolve(request.registry, config_url=cell.registry.url,
                       password_env=cell.registry.password_env)
    with Registry.open(location) as registry:
        prepared = prepare_check(request, registry)
        report(prepared.describe(session_path))
        if devices is None:
            sim_json = _collect_opening_devices(request, prepared, session_path, subscribers,
                                                on_run)
        else:
            sim_json = _collect_on(request, prepared, session_path, devices, identity or {},
                                   subscribers, on_run)
        return finish_check(prepared, request, registry, session_path, out_json, sim_json)


def _collect_opening_devices(request: CheckRequest, prepared: PreparedCheck,
                             session_path: Path, subscribers: Sequence[Any],
                             on_run: Callable[[Any], None] | None) -> dict[str, Any] | None:
    from station.run.collection import CollectRequest, open_collection

    collect = CollectRequest(cell=request.cell, plan_joints_deg=prepared.poses_deg,
                             sim=request.sim, purpose="check", source=check_source(prepared))
    with open_collection(collect, session_path) as (run, _cell):
        for subscriber in subscribers:
            run.subscribe(subscriber)
        if on_run is not None:
            on_run(run)
        run.run()
        return None if run.config.sim is None else run.config.sim.to_json()


def _collect_on(request: CheckRequest, prepared: PreparedCheck, session_path: Path,
                devices: Any, identity: dict[str, Any], subscribers: Sequence[Any],
                on_run: Callable[[Any], None] | None) -> dict[str, Any] | None:
    from station.run.collection import CollectionRun, new_session_config, sim_run

    sim = None if request.sim is None else sim_run(request.cell, request.sim)
    config = new_session_config(request.cell, sim, attended=False, purpose="check",
                                source=check_source(prepared))
    run = CollectionRun.new(session_path, config, identity, prepared.poses_deg, devices)
    summary = None
    try:
        for subscriber in subscribers:
            run.subscribe(subscriber)
        if on_run is not None:
            on_run(run)
        summary = run.run()
    finally:
        run.close(complete=summary is not None and not summary.stopped)
    if summary.stopped:
        raise StationError(f"{session_path}: the check stopped ({summary.stop_reason}); run "
                           "it again")
    return None if sim is None else sim.to_json()
