"""Pose files by type: a RobotCali-layout CSV (`station.model.data`) or an HDF5 session
(`station.session`), told apart by the file name's suffix.

Its own module so that neither the pose data nor the session store imports the other's
front door: `station.session` builds on `station.model.data`, this builds on both.
"""

from __future__ import annotations

from pathlib import Path

from station.errors import StationError
from station.model.data import PoseData, read_csv
from station.session.schema import SESSION_SUFFIXES


def is_session_path(path: str | Path) -> bool:
    """True when `path` names a session file (.h5 / .hdf5), whether or not it exists."""
    return Path(path).suffix.lower() in SESSION_SUFFIXES


def load_poses(path: str | Path) -> PoseData:
    """Load poses from a RobotCali-layout CSV or a station HDF5 session (by suffix)."""
    path = Path(path)
    if not path.exists():
        raise StationError(f"{path}: no such file")
    if is_session_path(path):
        from station.session import read_poses

        return read_poses(path)
    return read_csv(path)
