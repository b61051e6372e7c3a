"""The session file's layout in one place: names, dtypes, units, chunking, pose flags.

docs/session-format.md describes the same layout for people; keep the two in step.
"""

from __future__ import annotations

import enum
import re
import zlib

import numpy as np

SESSION_SUFFIXES = (".h5", ".hdf5")  # what a session file's name ends in

FORMAT = "station-session"
VERSION = 2  # 2: event rows carry the plan pose they are about (events/plan_index)
SUPPORTED_VERSIONS = (1, 2)

# h5py libver bounds: the v1.10 file format, the oldest that supports SWMR. Pinning the
# upper bound too keeps files readable by any HDF5 >= 1.10 viewer, whatever newer format
# features the HDF5 library this process links offers.
LIBVER = ("v110", "v110")

KIND_MAX_BYTES = 32
MESSAGE_MAX_BYTES = 1024

POSE_CHUNK_ROWS = 64
RAW_CHUNK_ROWS = 1024
EVENT_CHUNK_ROWS = 16

# Root attributes that describe who and what was calibrated (all strings, "" if unknown).
IDENTITY_FIELDS: dict[str, tuple[str, ...]] = {
    "robot": ("model", "serial", "controller", "robotware"),
    "sensor": ("model", "serial", "accuracy_mm", "resolution_mm", "calibration_ref",
               "calibration_due"),
    "indicator": ("model", "serial", "register_map"),
    "environment": ("ambient_temperature_c",),
}


class PoseFlag(enum.IntFlag):
    """Bits of the `poses/flags` column. A flag is a remark, not a rejection: rejected
    poses are never stored (they appear in the event log)."""

    NONE = 0
    RETRIED = 1 << 0  # a device read or move needed a retry (reconnect, timeout) at this pose
    LENGTH_UNSTABLE = 1 << 1  # the cable-length spread exceeded the configured limit
    JOINTS_MOVED = 1 << 2  # the joints changed during sampling beyond the configured limit
    NO_CARTESIAN = 1 << 3  # the controller reported no flange position (cartesian_mm is NaN)
    FEW_SAMPLES = 1 << 4  # fewer samples than configured were taken
    OPERATOR_ACCEPTED = 1 << 5  # accepted by the operator despite a warning
    IMPORTED = 1 << 6  # imported from a CSV: no raw samples, timestamps and spreads unknown
    RESUMED = 1 << 7  # first pose written after the session was resumed
    REFERENCE = 1 << 8  # a visit of the reference pose (plan row 0 and its copies)


# (name, dtype, per-row shape, units) of the pose table in group "poses".
POSE_COLUMNS: tuple[tuple[str, str, tuple[int, ...], str], ...] = (
    ("plan_index", "<i4", (), "1"),
    ("t_start_s", "<f8", (), "s"),
    ("t_end_s", "<f8", (), "s"),
    ("joints_deg", "<f8", (6,), "deg"),
    ("joints_spread_deg", "<f8", (6,), "deg"),
    ("cartesian_mm", "<f8", (3,), "mm"),
    ("cartesian_spread_mm", "<f8", (3,), "mm"),
    ("length_mm", "<f8", (), "mm"),
    ("length_spread_mm", "<f8", (), "mm"),
    ("n_samples", "<i4", (), "1"),
    ("flags", "<u4", (), "1"),
    ("raw_start", "<i8", (), "1"),
    ("raw_count", "<i8", (), "1"),
    ("crc32", "<u4", (), "1"),
)

# Raw samples of all poses, one flat table in group "raw"; pose_row points into "poses".
RAW_COLUMNS: tuple[tuple[str, str, tuple[int, ...], str], ...] = (
    ("pose_row", "<i4", (), "1"),
    ("time_s", "<f8", (), "s"),
    ("length_mm", "<f8", (), "mm"),
    ("joints_deg", "<f8", (6,), "deg"),
)

# The event log in group "events". kind and message are fixed-length UTF-8 strings
# (variable-length data lives in the global heap, which SWMR does not protect); plan_index
# is the plan pose the event is about, NO_POSE for none (version 2 on).
NO_POSE = -1
EVENT_COLUMNS_V1: tuple[tuple[str, str, tuple[int, ...], str], ...] = (
    ("time_s", "<f8", (), "s"),
    ("kind", f"S{KIND_MAX_BYTES}", (), ""),
    ("message", f"S{MESSAGE_MAX_BYTES}", (), ""),
    ("crc32", "<u4", (), "1"),
)
EVENT_COLUMNS: tuple[tuple[str, str, tuple[int, ...], str], ...] = (
    ("time_s", "<f8", (), "s"),
    ("kind", f"S{KIND_MAX_BYTES}", (), ""),
    ("plan_index", "<i4", (), "1"),
    ("message", f"S{MESSAGE_MAX_BYTES}", (), ""),
    ("crc32", "<u4", (), "1"),
)


def event_columns(version: int) -> tuple[tuple[str, str, tuple[int, ...], str], ...]:
    """The event table's columns in a file of format `version`."""
    return EVENT_COLUMNS_V1 if version < 2 else EVENT_COLUMNS


# Event kinds: the acquisition procedure logs its events under their kind's one name
# (station.collect.events.EventKind: "rejected", "skipped", ...). Version-1 files logged a
# rejected attempt as "reject"; LEGACY_KINDS reads that name as the same kind.
REJECTED = "rejected"
SKIPPED = "skipped"
LEGACY_KINDS = {"reject": REJECTED}


def event_kind(stored: str) -> str:
    """The kind an event log's `kind` tag means (its one name, for older names too)."""
    return LEGACY_KINDS.get(stored, stored)


def pose_message(plan_index: int, text: str) -> str:
    """The log message of an event about one plan pose ("plan pose 12: reason")."""
    return f"plan pose {plan_index}: {text}"


def pose_text(plan_index: int, message: str) -> str:
    """What `pose_message` said about the pose (the reason), from its message."""
    return message.removeprefix(f"plan pose {plan_index}: ")


_LEGACY_PLAN_POSE = re.compile(r"\bplan pose (\d+)\b")


def legacy_plan_index(kind: str, message: str) -> int | None:
    """The plan pose a version-1 event is about: those files name it only in the message
    of a rejected attempt or a skipped pose ("plan pose 12: ..."); None for the others."""
    if event_kind(kind) not in (REJECTED, SKIPPED):
        return None
    match = _LEGACY_PLAN_POSE.search(message)
    return int(match.group(1)) if match else None

# Compound scalar committed last for every pose and event: rows at and above these counts
# are a write in progress and are ignored.
COMMITTED_DTYPE = np.dtype([("poses", "<i8"), ("events", "<i8")])


def pose_crc(row: dict[str, np.ndarray], raw: dict[str, np.ndarray]) -> int:
    """CRC-32 of one pose row (all columns but crc32) and its raw samples, little-endian."""
    crc = 0
    for name, dtype, _shape, _units in POSE_COLUMNS:
        if name != "crc32":
            crc = zlib.crc32(np.ascontiguousarray(row[name], dtype=dtype).tobytes(), crc)
    for name, dtype, _shape, _units in RAW_COLUMNS:
        crc = zlib.crc32(np.ascontiguousarray(raw[name], dtype=dtype).tobytes(), crc)
    return crc


def event_crc(time_s: float, kind: bytes, message: bytes, plan_index: int | None = None) -> int:
    """CRC-32 of one event row: time, kind, message as stored, then (version 2 on) the
    plan index; plan_index None: a version-1 row, which has none."""
    crc = zlib.crc32(np.asarray(time_s, dtype="<f8").tobytes())
    crc = zlib.crc32(np.asarray(kind, dtype=f"S{KIND_MAX_BYTES}").tobytes(), crc)
    crc = zlib.crc32(np.asarray(message, dtype=f"S{MESSAGE_MAX_BYTES}").tobytes(), crc)
    if plan_index is None:
        return crc
    return zlib.crc32(np.asarray(plan_index, dtype="<i4").tobytes(), crc)


def text_crc(text: str) -> int:
    """CRC-32 of a UTF-8 string (the configuration JSON)."""
    return zlib.crc32(text.encode("utf-8"))


def array_crc(values: np.ndarray, dtype: str = "<f8") -> int:
    """CRC-32 of an array as stored little-endian (the plan)."""
    return zlib.crc32(np.ascontiguousarray(values, dtype=dtype).tobytes())
