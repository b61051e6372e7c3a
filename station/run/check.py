"""A drift check's run: measure the reference poses of the current calibration, compare,
write CHECK.json and record the check in the history (`station check`, the TUI).

The calibration is the robot's current one in the registry (station.registry.store: its
latest PASS certificate, or the one --make-current chose), and the check says which entry
that is. A calibration file given instead (--cal) must be that same calibration when the
robot has a current one (`require_same_calibration`: both digests named otherwise), so
the history never records a verdict on a calibration the robot is not using.
"""

from __future__ import annotations

import datetime as dt
import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station.check.compare import choose_reference_poses, compare, thresholds
from station.errors import StationError
from station.inputs.outputs import archive, archived_line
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
    force: bool = False  # archive an existing CHECK.json and its session (records)


def _calibration(request: CheckRequest, registry: Any
                 ) -> tuple[Calibration, Path, dict[str, Any] | None]:
    """The calibration to check, its file, and the registry entry of the robot's current
    calibration (None when it has none)."""
    from station.model.calibration import read_calibration
    from station.model.digest import require_same_calibration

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
                advice="check the current one (leave out --cal), or choose this one's "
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
    from station.inputs.files import check_output_file
    from station.inputs.outputs import refuse_existing

    for path, what in ((out_json, "check JSON"), (session_path, "check session")):
        check_output_file(path, what)
    refuse_existing([out_json, session_path], "drift check", force=force, record=True)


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
    check_outputs(out_json, session_path, request.force)
    location = resolve(request.registry, config_url=cell.registry.url,
                       password_env=cell.registry.password_env)
    with Registry.open(location) as registry:
        calibration, cal_path, current = _calibration(request, registry)
        robot_check = check_same_robot(calibration.robot_serial, cell.identity.robot_serial,
                                       other_robot=request.other_robot, target="cell")
        if calibration.digest_warning:
            report(calibration.digest_warning)
        if current is not None:
            report(f"check: calibration of registry entry {current['id']} "
                   f"({current['certificate_id']}, recorded {current['recorded_utc']}), the "
                   f"current calibration of robot {current['robot_serial'] or '(no serial)'}")
        archived = archive([out_json, session_path]) if request.force else []
        if archived:
            report(archived_line(archived, "check"))
        digest = calibration.digest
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
            "registry_current_entry": None if current is None else current["id"],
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
