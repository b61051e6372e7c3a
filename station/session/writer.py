"""Append-only, crash-safe writer of a session file (layout: docs/session-format.md).

Crash safety, in short: the file is written in HDF5 SWMR mode (v1.10 format), in which
the library orders its metadata writes so that the file on disk is consistent at every
moment; and each pose is committed in two steps, each followed by a flush: first all its
data (pose row, raw samples), then the `committed` counter. Readers trust only rows below
the counter, so a writer killed at any instant loses at most the pose in progress.
`SessionWriter.resume` clears the "open for write" flags a killed writer leaves, drops the
partial pose and continues.
"""

from __future__ import annotations

import contextlib
import datetime as dt
import fcntl
import json
import math
import os
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import h5py
import numpy as np

from station import __version__
from station.errors import StationError
from station.session import schema
from station.session.reader import Session, load_session
from station.session.record import PoseRecord, to_rows
from station.session.superblock import clear_status_flags


def utc_now_iso() -> str:
    """Current UTC time as ISO 8601 with milliseconds and a Z suffix."""
    now = dt.datetime.now(dt.UTC)
    return now.isoformat(timespec="milliseconds").replace("+00:00", "Z")


def _identity_attributes(identity: dict[str, Any], where: str) -> dict[str, str]:
    """Flatten the nested identity dict into root attributes (see IDENTITY_FIELDS)."""
    attrs: dict[str, str] = {}
    unknown = sorted(set(identity) - set(schema.IDENTITY_FIELDS) - {"operator"})
    if unknown:
        raise StationError(f"{where}: unknown identity key(s) {', '.join(unknown)}")
    for group, fields in schema.IDENTITY_FIELDS.items():
        given = identity.get(group) or {}
        if not isinstance(given, dict):
            raise StationError(f"{where}: identity[{group!r}] must be a mapping")
        extra = sorted(set(given) - set(fields))
        if extra:
            raise StationError(f"{where}: unknown identity[{group!r}] key(s) {', '.join(extra)}")
        for field in fields:
            value = given.get(field)
            if field == "register_map":
                if value is not None and not isinstance(value, dict):
                    raise StationError(
                        f"{where}: identity['indicator']['register_map'] must be a mapping"
                    )
                attrs[f"{group}_{field}"] = json.dumps(value or {}, sort_keys=True)
            else:
                attrs[f"{group}_{field}"] = "" if value is None else str(value)
    operator = identity.get("operator")
    attrs["operator"] = "" if operator is None else str(operator)
    return attrs


def _one_line(exc: BaseException) -> str:
    """An h5py/OS error message on one line (HDF5's contain newlines), not too long."""
    return " ".join(str(exc).split())[:300]


def _table(group: h5py.Group, columns, chunk_rows: int) -> None:
    for name, dtype, shape, units in columns:
        ds = group.create_dataset(
            name,
            shape=(0, *shape),
            maxshape=(None, *shape),
            chunks=(chunk_rows, *shape),
            dtype=dtype,
        )
        ds.attrs["units"] = units


def _write_header(path: Path, attrs: dict[str, str], config_json: str, plan: np.ndarray) -> None:
    """A new, empty session at `path`: root attributes, the config, the plan, the empty
    tables and the commit counter (docs/session-format.md)."""
    with h5py.File(path, "w", libver=schema.LIBVER, locking=False) as f:
        f.attrs["format"] = schema.FORMAT
        f.attrs["version"] = np.int64(schema.VERSION)
        f.attrs["created"] = utc_now_iso()
        f.attrs["station_version"] = __version__
        for key, value in attrs.items():
            f.attrs[key] = value
        f.attrs["complete"] = False
        # fixed size, so that close() can fill it in place while in SWMR mode
        f.attrs.create("completed", np.bytes_(b""), dtype=f"S{len(utc_now_iso())}")
        ds = f.create_dataset("config", data=config_json, dtype=h5py.string_dtype("utf-8"))
        ds.attrs["units"] = ""
        ds.attrs["content_type"] = "application/json"
        ds.attrs["crc32"] = np.uint32(schema.text_crc(config_json))
        ds = f.create_dataset("plan/joints_deg", data=plan)
        ds.attrs["units"] = "deg"
        ds.attrs["crc32"] = np.uint32(schema.array_crc(plan))
        _table(f.create_group("poses"), schema.POSE_COLUMNS, schema.POSE_CHUNK_ROWS)
        _table(f.create_group("raw"), schema.RAW_COLUMNS, schema.RAW_CHUNK_ROWS)
        _table(f.create_group("events"), schema.event_columns(schema.VERSION),
               schema.EVENT_CHUNK_ROWS)
        ds = f.create_dataset("committed", data=np.zeros((), dtype=schema.COMMITTED_DTYPE))
        ds.attrs["units"] = "1"


def _encode(text: str, max_bytes: int) -> bytes:
    """UTF-8 bytes of `text`, cut at a character boundary to fit `max_bytes`."""
    data = text.encode("utf-8")
    if len(data) <= max_bytes:
        return data
    return data[: max_bytes - 3].decode("utf-8", errors="ignore").encode("utf-8") + b"..."


class SessionWriter:
    """Writes one session file pose by pose; see the module docstring for crash safety.

    Make one with `SessionWriter.create` (new session) or `SessionWriter.resume` (continue
    an incomplete one). Use it as a context manager: leaving the block closes the file
    with `complete` false unless `close(complete=True)` was called inside it. One writer
    per file: the writer holds an exclusive lock (flock) on the file while open.
    """

    def __init__(self, path: Path, lock_fd: int, fsync: bool) -> None:
        """Internal: use `create` or `resume`."""
        self.path = path
        self._lock_fd = lock_fd
        self._fsync = fsync
        self._file: h5py.File | None = None
        self._broken: str | None = None
        self._n_poses = 0
        self._n_raw = 0
        self._n_events = 0
        self._version = schema.VERSION  # a resumed file keeps its own
        self._done: set[int] = set()
        self.plan_joints_deg = np.empty((0, 6))
        self.config: dict[str, Any] = {}
        self.identity: dict[str, Any] = {}

    # ----------------------------------------------------------------- opening
    @classmethod
    def create(
        cls,
        path: str | Path,
        identity: dict[str, Any],
        config: dict[str, Any],
        plan_joints_deg: np.ndarray,
        *,
        overwrite: bool = False,
        fsync: bool = False,
    ) -> SessionWriter:
        """Create a new session file and open it for appending poses.

        identity: {"robot": {"model", "serial", "controller", "robotware"},
            "sensor": {"model", "serial"}, "indicator": {"model", "serial",
            "register_map" (mapping)}, "operator": str}; every key optional, unknown keys
            are an error (they would be typos).
        config: the full station configuration (JSON-serialisable), stored verbatim.
        plan_joints_deg: (P, 6) planned joint angles, deg.
        overwrite: replace an existing file (default: refuse; a session is a record).
        fsync: also fsync after each commit, so committed poses survive a power cut, not
            only a killed process (costs a few ms per pose on most disks).

        The header is written to a temporary file that is renamed into place, so `path`
        either does not exist or is a valid empty session.
        """
        path = Path(path)
        if path.suffix.lower() not in schema.SESSION_SUFFIXES:
            raise StationError(f"{path}: a session file must end in .h5 or .hdf5")
        if path.exists() and not overwrite:
            raise StationError(f"{path}: already exists; refusing to overwrite a session")
        plan = np.asarray(plan_joints_deg, dtype="<f8")
        if plan.ndim != 2 or plan.shape[1] != 6 or plan.shape[0] == 0:
            raise StationError(
                f"{path}: the plan must be P x 6 joint angles (P >= 1), got {plan.shape}"
            )
        if not np.all(np.isfinite(plan)):
            raise StationError(f"{path}: the plan has NaN or infinite joint angles")
        try:
            config_json = json.dumps(config, sort_keys=True, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise StationError(
                f"{path}: the configuration is not JSON-serialisable ({_one_line(exc)})"
            ) from None
        attrs = _identity_attributes(identity, str(path))
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            _write_header(tmp, attrs, config_json, plan)
            with open(tmp, "rb+") as handle:
                os.fsync(handle.fileno())
            os.replace(tmp, path)
            if fsync:
                directory = os.open(path.parent, os.O_RDONLY)
                try:
                    os.fsync(directory)
                finally:
                    os.close(directory)
        except (OSError, RuntimeError) as exc:
            with contextlib.suppress(OSError):
                tmp.unlink()
            raise StationError(f"{path}: cannot create session file ({_one_line(exc)})") from None
        lock_fd = cls._lock(path)
        try:
            writer = cls._open(path, lock_fd, fsync, load_session(path))
        except BaseException:
            os.close(lock_fd)
            raise
        writer.log_event("create", f"session created by station {__version__}")
        return writer

    @classmethod
    def resume(cls, path: str | Path, *, fsync: bool = False) -> SessionWriter:
        """Reopen an incomplete session for appending, after its last committed pose.

        A pose that was being written when the previous writer died (rows at or above the
        committed counter) is discarded; nothing committed is rewritten. Raises
        StationError if the file is not a readable session, is complete, or another
        writer has it open. `done_plan_indices`, `plan_joints_deg` and `config` tell the
        procedure where to continue.
        """
        path = Path(path)
        if not path.is_file():
            raise StationError(f"{path}: no such session file")
        lock_fd = cls._lock(path)
        try:
            session = load_session(path)  # validates everything committed, checksums too
            if session.complete:
                raise StationError(f"{path}: the session is complete; nothing to resume")
            clear_status_flags(path)
            writer = cls._open(path, lock_fd, fsync, session)
        except BaseException:
            os.close(lock_fd)
            raise
        dropped = writer.discard_uncommitted()
        note = f"; discarded a partial pose ({dropped} rows)" if dropped else ""
        writer.log_event("resume", f"resumed after {writer.n_poses} committed poses{note}")
        return writer

    def discard_uncommitted(self) -> int:
        """Cut every table back to its committed rows (a pose a dead writer left half
        written); return how many rows were dropped. On failure the writer is closed."""
        try:
            return self._truncate()
        except (OSError, RuntimeError) as exc:
            self._file.close()
            self._release()
            raise StationError(f"{self.path}: cannot reopen for writing ({_one_line(exc)})"
                               ) from None

    def _truncate(self) -> int:
        dropped = 0
        for datasets, keep in (
            (self._pose_ds, self._n_poses),
            (self._raw_ds, self._n_raw),
            (self._event_ds, self._n_events),
        ):
            for ds in datasets.values():
                if ds.shape[0] != keep:
                    dropped = max(dropped, ds.shape[0] - keep)
                    ds.resize(keep, axis=0)
        if dropped:
            self._sync(self._file)
        return dropped

    @staticmethod
    def _lock(path: Path) -> int:
        """Exclusive advisory lock for the writer's lifetime (HDF5 drops its own lock in
        SWMR mode, so without this two writers could open one file)."""
        fd = os.open(path, os.O_RDWR)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            raise StationError(f"{path}: another writer has this session open") from None
        return fd

    @staticmethod
    def _open_swmr(path: Path) -> h5py.File:
        """Open r+ directly in SWMR-write mode (one superblock write sets both status
        flags, so there is no moment at which the file is open for plain writing)."""
        fapl = h5py.h5p.create(h5py.h5p.FILE_ACCESS)
        fapl.set_libver_bounds(h5py.h5f.LIBVER_V110, h5py.h5f.LIBVER_V110)
        fapl.set_file_locking(False, True)
        fid = h5py.h5f.open(
            os.fsencode(path), h5py.h5f.ACC_RDWR | h5py.h5f.ACC_SWMR_WRITE, fapl=fapl
        )
        return h5py.File(fid)

    @classmethod
    def _open(cls, path: Path, lock_fd: int, fsync: bool, session: Session) -> SessionWriter:
        """Open the locked `path` for SWMR writing and take the writer's state from
        `session` (its validated content)."""
        writer = cls(path, lock_fd, fsync)
        try:
            writer._file = cls._open_swmr(path)
        except (OSError, RuntimeError) as exc:
            raise StationError(f"{path}: cannot open for writing ({_one_line(exc)})") from None
        writer._n_poses = session.n_poses
        writer._n_raw = len(session.raw)
        writer._n_events = len(session.events)
        writer._version = session.version
        writer._done = set(session.done_plan_indices)
        writer.plan_joints_deg = session.plan_joints_deg
        writer.config = session.config
        writer.identity = session.identity
        g = writer._file
        writer._pose_ds = {name: g["poses"][name] for name, *_ in schema.POSE_COLUMNS}
        writer._raw_ds = {name: g["raw"][name] for name, *_ in schema.RAW_COLUMNS}
        writer._event_ds = {name: g["events"][name]
                            for name, *_ in schema.event_columns(session.version)}
        writer._committed = g["committed"]
        return writer

    # ----------------------------------------------------------------- state
    @property
    def n_poses(self) -> int:
        """Committed poses in the file."""
        return self._n_poses

    @property
    def done_plan_indices(self) -> frozenset[int]:
        """Plan indices already stored (a resumed collection skips these)."""
        return frozenset(self._done)

    @property
    def closed(self) -> bool:
        return self._file is None

    # ----------------------------------------------------------------- writing
    def append_pose(self, record: PoseRecord) -> int:
        """Store one accepted pose and commit it; return its row in the pose table.

        When this returns, the pose is in the file (flushed) and survives the process
        being killed. Raises StationError for an invalid record, a plan index outside the
        plan or already stored, or a write failure (after which the writer refuses further
        writes; what was committed before stays readable).
        """
        f = self._writable()
        where = str(self.path)
        plan_index = int(record.plan_index)
        if not 0 <= plan_index < self.plan_joints_deg.shape[0]:
            raise StationError(
                f"{where}: plan index {plan_index} outside the plan "
                f"(0..{self.plan_joints_deg.shape[0] - 1})"
            )
        if plan_index in self._done:
            raise StationError(f"{where}: plan pose {plan_index} is already stored")
        row_index = self._n_poses
        row, raw = to_rows(record, row_index, self._n_raw, where)
        row["crc32"] = np.uint32(schema.pose_crc(row, raw))
        k = int(row["raw_count"])
        try:
            if k:
                start = self._n_raw
                for name, ds in self._raw_ds.items():
                    ds.resize(start + k, axis=0)
                    ds[start : start + k] = raw[name]
            for name, ds in self._pose_ds.items():
                ds.resize(row_index + 1, axis=0)
                ds[row_index] = row[name]
            self._sync(f)  # the data is on disk before the counter says it exists
            self._commit(row_index + 1, self._n_events)
        except (OSError, RuntimeError) as exc:
            self._broken = _one_line(exc)
            raise StationError(
                f"{where}: writing plan pose {plan_index} failed ({_one_line(exc)})"
            ) from None
        self._n_poses = row_index + 1
        self._n_raw += k
        self._done.add(plan_index)
        return row_index

    def log_event(self, kind: str, message: str, time_s: float | None = None, *,
                  plan_index: int | None = None) -> None:
        """Append an event (connect, retry, rejected attempt, operator note, ...) and commit it.

        kind: a short tag, at most 32 bytes of UTF-8 (e.g. "connect", "retry", "rejected",
        "note"). message: free text; longer than 1024 bytes is cut with "...".
        time_s: s since epoch (UTC), default now. plan_index: the plan pose the event is
        about (None: none); a resumed version-1 file has no place for it (its messages
        name the pose).
        """
        f = self._writable()
        kind_bytes = kind.encode("utf-8")
        if not kind_bytes or len(kind_bytes) > schema.KIND_MAX_BYTES:
            raise StationError(f"{self.path}: event kind {kind!r} must be 1..32 bytes")
        message_bytes = _encode(message, schema.MESSAGE_MAX_BYTES)
        t = time.time() if time_s is None else float(time_s)
        if not math.isfinite(t):
            raise StationError(f"{self.path}: event time must be finite")
        index = None
        if self._version >= 2:
            index = schema.NO_POSE if plan_index is None else int(plan_index)
            if not 0 <= index < 2**31 and index != schema.NO_POSE:
                raise StationError(f"{self.path}: event plan index {plan_index} out of range")
        values = {
            "time_s": np.float64(t),
            "kind": np.bytes_(kind_bytes),
            "plan_index": np.int32(schema.NO_POSE if index is None else index),
            "message": np.bytes_(message_bytes),
            "crc32": np.uint32(schema.event_crc(t, kind_bytes, message_bytes, index)),
        }
        row = self._n_events
        try:
            for name, ds in self._event_ds.items():
                ds.resize(row + 1, axis=0)
                ds[row] = values[name]
            self._sync(f)
            self._commit(self._n_poses, row + 1)
        except (OSError, RuntimeError) as exc:
            self._broken = _one_line(exc)
            raise StationError(f"{self.path}: writing an event failed ({_one_line(exc)})") from None
        self._n_events = row + 1

    def _commit(self, n_poses: int, n_events: int) -> None:
        value = np.zeros((), dtype=schema.COMMITTED_DTYPE)
        value["poses"] = n_poses
        value["events"] = n_events
        self._committed[()] = value
        self._sync(self._file)

    def _sync(self, f: h5py.File) -> None:
        f.flush()
        if self._fsync:
            os.fsync(self._lock_fd)

    def _writable(self) -> h5py.File:
        if self._file is None:
            raise StationError(f"{self.path}: the session writer is closed")
        if self._broken is not None:
            raise StationError(
                f"{self.path}: an earlier write failed ({self._broken}); resume the session"
            )
        return self._file

    # ----------------------------------------------------------------- closing
    def close(self, complete: bool = False) -> None:
        """Close the file. complete=True marks the collection as closed cleanly (root
        attributes `complete` true and `completed` = now); otherwise the session stays
        incomplete and can be resumed. Closing twice is harmless. complete=True after a
        failed write closes the file incomplete and raises StationError."""
        if self._file is None:
            return
        if complete and self._broken is not None:
            with contextlib.suppress(StationError):
                self.close(complete=False)
            raise StationError(
                f"{self.path}: not marked complete: an earlier write failed ({self._broken})"
            )
        try:
            if complete and self._broken is None:
                self.log_event("close", f"collection complete with {self._n_poses} poses")
                # existing attributes, same size: modified in place, allowed in SWMR mode
                self._file.attrs.modify("completed", np.bytes_(utc_now_iso().encode("ascii")))
                self._file.attrs.modify("complete", True)
                self._sync(self._file)
            self._file.close()
            self._file = None
        except (OSError, RuntimeError) as exc:
            raise StationError(
                f"{self.path}: closing the session failed ({_one_line(exc)})"
            ) from None
        finally:
            if self._file is not None:
                with contextlib.suppress(Exception):
                    self._file.close()
                self._file = None
            self._release()

    def _release(self) -> None:
        if self._lock_fd >= 0:
            os.close(self._lock_fd)
            self._lock_fd = -1

    def __enter__(self) -> SessionWriter:
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        if exc is not None and self._file is not None and self._broken is None:
            with contextlib.suppress(StationError):
                self.log_event("abort", f"{exc_type.__name__ if exc_type else 'error'}: {exc}")
        self.close(complete=False)
