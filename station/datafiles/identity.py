"""The robot a pose source belongs to: its serial and controller, for CAL.json and checks.

A station HDF5 session records the robot's identity (serial, controller) at collection; a
RobotCali-layout CSV records none. `robot_identity(path)` gives both as strings ("" when
not recorded), so `station identify` can stamp them on the calibration and `evaluate`,
`compensate` and `validate` can check a session against the calibration's robot
(`station.model.digest.check_same_robot`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from station.session.schema import SESSION_SUFFIXES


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
    from station.session import read_session

    return session_robot_identity(read_session(path).identity)


def session_robot_identity(identity: dict) -> RobotIdentity:
    """RobotIdentity from a session's nested identity dict (`Session.identity`)."""
    robot = identity.get("robot") or {}
    return RobotIdentity(
        robot_serial=str(robot.get("serial", "") or ""),
        controller=str(robot.get("controller", "") or ""),
    )
