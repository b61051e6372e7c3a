"""Pose files by type, and the robot they belong to: a RobotCali-layout CSV
(`station.model.data`) or an HDF5 session (`station.session.reader`), told apart by the
file name's suffix.

  `load_poses(path)`      the poses as PoseData, with the file's SHA-256
  `is_session_path(path)` a session's name, whether or not it exists
  `robot_identity(path)`  the serial and controller a file records, for CAL.json and the
                          checks of evaluate, compensate and validate
                          (`station.model.digest.check_same_robot`); a CSV records none

A CSV loads no HDF5 reader: the session's reader is imported when a session is read.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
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
        from station.session.reader import read_poses  # h5py: a CSV loads no HDF5 reader

        data = read_poses(path)
    else:
        data = read_csv(path)
    if sha256_file(path) != before:
        raise StationError(f"{path}: the file changed while it was read")
    return replace(data, source_sha256=before)


@dataclass(frozen=True)
class RobotIdentity:
    """Robot serial and controller name ("" = not recorded)."""

    robot_serial: str = ""
    controller: str = ""


def robot_identity(path: str | Path) -> RobotIdentity:
    """The robot identity a pose file records: a session's robot serial and controller."""
    path = Path(path)
    if path.suffix.lower() not in SESSION_SUFFIXES:
        return RobotIdentity()
    from station.session.reader import read_session  # h5py: a CSV loads no HDF5 reader

    return session_robot_identity(read_session(path).identity)


def session_robot_identity(identity: dict) -> RobotIdentity:
    """RobotIdentity from a session's nested identity dict (`Session.identity`)."""
    robot = identity.get("robot") or {}
    return RobotIdentity(
        robot_serial=str(robot.get("serial", "") or ""),
        controller=str(robot.get("controller", "") or ""),
    )
