"""A drift check's run: measure the reference poses of the current calibration, compare,
write CHECK.json and record the check in the history (`station check`, the TUI)."""

from __future__ import annotations

import datetime as dt
import json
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


def run_check(request: CheckRequest, out_json: Path, *, report: Any = print,
              subscribers: Any = ()) -> dict[str, Any]:
    """Measure the reference poses into OUT.h5 (next to `out_json`), compare, write
    CHECK.json, record the check in the registry; returns CHECK.json's content."""
    from station.model.digest import check_same_robot, sha256_file
    from station.registry import Registry, resolve
    from station.run.collection import CollectRequest, collect_session
    from station.session import read_session

    cell = request.cell
    session_path = out_json.with_suffix(".h5")
    for path in (out_json, session_path):
        if path.exists():
            raise StationError(f"{path}: already exists; choose another --out")
    location = resolve(request.registry, config_url=cell.registry.url,
                       password_env=cell.registry.password_env)
    with Registry.open(location) as registry:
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
        report(f"check: {poses.shape[0]} reference poses of calibration {digest[:12]} "
               f"({'stored' if stored is not None else 'chosen now, stored'}) -> {session_path}")
        outcome = collect_session(
            CollectRequest(cell=cell, plan_joints_deg=poses, sim=request.sim, purpose="check",
                           source={"kind": "drift-check", "calibration_digest": digest}),
            session_path, subscribers)
        session = read_session(session_path)
        if session.n_poses == 0:
            raise StationError(f"{session_path}: no reference pose could be measured "
                               f"({outcome.summary.stop_reason or 'all skipped'})")
        figures = compare(calibration, session.pose_data(), limits)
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
            "calibration_digest": digest,
            "calibration_file": str(cal_path),
            "robot_check": robot_check,
            "session_path": str(session_path),
            "session_sha256": sha256_file(session_path),
            "measured_utc": dt.datetime.fromtimestamp(time_span[0], dt.UTC)
            .isoformat(timespec="seconds").replace("+00:00", "Z"),
            "sim": None if outcome.config.sim is None else outcome.config.sim.to_json(),
            "reference_joints_deg": np.asarray(poses).tolist(),
        }
        out_json.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
        from station.registry.records import check_record

        try:
            doc["registry_entry"] = registry.record(*check_record(doc, calibration, out_json,
                                                                  session_path))
        except StationError as exc:
            raise StationError(f"check written to {out_json} but NOT recorded in the history: "
                               f"{exc}") from None
        doc["registry"] = location.shown
        return doc
