"""HDF5 session store: the record of truth of a calibration collection.

One file per session (docs/session-format.md): identity, configuration, plan, one row per
accepted pose with its raw samples, and an event log. `SessionWriter` appends pose by pose
and survives being killed at any moment (at most the pose in progress is lost);
`read_session` loads and validates a file; `read_poses` gives identification its input.

    with SessionWriter.create("s.h5", identity, config, plan_joints_deg) as writer:
        writer.append_pose(record)       # committed and flushed when it returns
        writer.close(complete=True)
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.lazy_face import lazy_face

if TYPE_CHECKING:
    from station.session.pose_files import (
        RobotIdentity,
        is_session_path,
        load_poses,
        robot_identity,
        session_robot_identity,
    )
    from station.session.reader import (
        Event,
        PoseTable,
        RawPose,
        RawSamples,
        Session,
        read_poses,
        read_session,
    )
    from station.session.record import PoseRecord
    from station.session.schema import FORMAT, VERSION, PoseFlag
    from station.session.writer import SessionWriter

# Names resolved on first use (PEP 562), so that `station.session.schema` and the
# pose record can be used without importing h5py (a CSV identification needs neither).
_EXPORTS = {
    "Event": "reader",
    "PoseTable": "reader",
    "RawPose": "reader",
    "RawSamples": "reader",
    "Session": "reader",
    "read_poses": "reader",
    "read_session": "reader",
    "RobotIdentity": "pose_files",
    "is_session_path": "pose_files",
    "load_poses": "pose_files",
    "robot_identity": "pose_files",
    "session_robot_identity": "pose_files",
    "PoseRecord": "record",
    "FORMAT": "schema",
    "VERSION": "schema",
    "PoseFlag": "schema",
    "SessionWriter": "writer",
}

__all__ = [
    "FORMAT",
    "VERSION",
    "Event",
    "PoseFlag",
    "PoseRecord",
    "PoseTable",
    "RawPose",
    "RawSamples",
    "Session",
    "SessionWriter",
    "RobotIdentity",
    "is_session_path",
    "load_poses",
    "read_poses",
    "robot_identity",
    "session_robot_identity",
    "read_session",
]


__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
