"""Pose files by type: a RobotCali-layout CSV (`station.model.data`) or an HDF5 session
(`station.session`), told apart by the file name's suffix.

Its own module so that neither the pose data nor the session store imports the other's
front door: `station.session` builds on `station.model.data`, this builds on both.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from station.errors import StationError
from station.model.data import PoseData, read_csv
from station.model.digest import sha256_file
from station.session.schema import SESSION_SUFFIXES


def is_session_path(path: str | Path) -> bool:
    """True when `path` names a session file (.h5 / .hdf5), whether or not it exists."""
    return Path(path).suffix.lower() in SESSION_SUFFIXES


def load_poses(path: str | Path) -> PoseData:
    """Load poses from a RobotCali-layout CSV or a station HDF5 session (by suffix), with
    the file's SHA-256 (`PoseData.source_sha256`: the calibration names its data by it)."""
    path = Path(path)
    if not path.exists():
        raise StationError(f"{path}: no such file")
    before = sha256_file(path)
    if is_session_path(path):
        from station.session import read_poses

        data = read_poses(path)
    else:
        data = read_csv(path)
    if sha256_file(path) != before:
        raise StationError(f"{path}: the file changed while it was read")
    return replace(data, source_sha256=before)
