"""CSV <-> session conversion: import RobotCali-layout poses, export a session's poses.

Imported rows keep the CSV's numbers exactly (float64 both ways; `station.model.data.write_csv`
writes 12 significant digits, no float noise), so CSV -> session -> CSV reproduces
values of up to 12 significant digits bit for bit.
What a CSV does not have is marked as unknown: timestamps and spreads NaN, no raw samples,
n_samples 0, flag IMPORTED (plus NO_CARTESIAN without x,y,z). The plan is the CSV's joints.
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path
from typing import Any

from station.errors import StationError
from station.inputs.poses import check_pose_count
from station.model.data import read_csv, write_csv
from station.session.reader import read_poses, read_session
from station.session.record import PoseRecord
from station.session.schema import PoseFlag
from station.session.writer import SessionWriter


def import_csv(
    csv_path: str | Path,
    out_path: str | Path,
    identity: dict[str, Any],
    *,
    overwrite: bool = False,
) -> int:
    """Write the poses of a RobotCali CSV as a complete session; return the pose count."""
    csv_path, out_path = Path(csv_path), Path(out_path)
    data = read_csv(csv_path)
    check_pose_count(data.n_poses, str(csv_path), purpose="a complete session")
    digest = hashlib.sha256(csv_path.read_bytes()).hexdigest()
    config = {"source": {"kind": "csv-import", "file": csv_path.name, "sha256": digest}}
    flags = PoseFlag.IMPORTED | (
        PoseFlag.NONE if data.cartesian_mm is not None else PoseFlag.NO_CARTESIAN
    )
    nan = math.nan
    with SessionWriter.create(
        out_path, identity, config, data.joints_deg, overwrite=overwrite
    ) as writer:
        writer.log_event(
            "import", f"importing {data.n_poses} poses from {csv_path.name} (sha256 {digest})"
        )
        for i in range(data.n_poses):
            writer.append_pose(
                PoseRecord(
                    plan_index=i,
                    t_start_s=nan,
                    t_end_s=nan,
                    joints_deg=data.joints_deg[i],
                    joints_spread_deg=None,
                    cartesian_mm=None if data.cartesian_mm is None else data.cartesian_mm[i],
                    cartesian_spread_mm=None,
                    length_mm=float(data.length_mm[i]),
                    length_spread_mm=nan,
                    n_samples=0,
                    flags=int(flags),
                    raw_time_s=[],
                    raw_length_mm=[],
                )
            )
        writer.close(complete=True)
    return data.n_poses


def export_csv(session_path: str | Path, out_path: str | Path, *, overwrite: bool = False) -> int:
    """Write a session's committed poses as a RobotCali CSV; return the pose count."""
    out_path = Path(out_path)
    if out_path.exists() and not overwrite:
        raise StationError(f"{out_path}: already exists (use --force to replace it)")
    data = read_poses(session_path)
    try:
        write_csv(data, out_path)
    except OSError as exc:
        raise StationError(f"{out_path}: cannot write ({exc.strerror or exc})") from None
    return data.n_poses


def is_complete(session_path: str | Path) -> tuple[bool, int, int]:
    """(complete, stored poses, planned poses) of a session."""
    session = read_session(session_path)
    return session.complete, session.n_poses, int(session.plan_joints_deg.shape[0])
