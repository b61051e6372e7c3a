"""Open, validate and load a session file (layout: docs/session-format.md).

Everything that can be wrong with a file becomes a `StationError` naming the file and the
problem: not HDF5, HDF5 of another kind, an unsupported version, truncated or corrupt
(HDF5 metadata checksums, and our CRC-32 of every pose, event, the plan and the config),
or row counts that do not agree. Only rows below the `committed` counter are read: rows
above it are a pose a killed writer had not finished.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from station.errors import StationError
from station.inputs.kinds import HDF5_MAGIC
from station.model.data import PoseData, validate
from station.session import schema
from station.session.global_heap import endless_collection
from station.session.record import PoseRecord
from station.session.superblock import clear_status_flags, read_superblock

# What h5py raises for unreadable or inconsistent HDF5 content (it maps HDF5 errors to
# OSError, KeyError, ValueError, TypeError and RuntimeError subclasses).
_H5_ERRORS = (OSError, KeyError, ValueError, TypeError, RuntimeError, UnicodeDecodeError)


@dataclass(frozen=True)
class PoseTable:
    """The committed pose rows as arrays (n rows; see docs/session-format.md for columns)."""

    plan_index: np.ndarray
    t_start_s: np.ndarray
    t_end_s: np.ndarray
    joints_deg: np.ndarray
    joints_spread_deg: np.ndarray
    cartesian_mm: np.ndarray
    cartesian_spread_mm: np.ndarray
    length_mm: np.ndarray
    length_spread_mm: np.ndarray
    n_samples: np.ndarray
    flags: np.ndarray
    raw_start: np.ndarray
    raw_count: np.ndarray
    crc32: np.ndarray

    def __len__(self) -> int:
        return int(self.plan_index.shape[0])


@dataclass(frozen=True)
class RawPose:
    """The raw samples of one pose (views into `RawSamples`)."""

    time_s: np.ndarray
    length_mm: np.ndarray
    joints_deg: np.ndarray  # (k, 6), NaN where joints were not read


@dataclass(frozen=True)
class RawSamples:
    """All raw samples in one flat table; `for_pose(row)` slices one pose's samples."""

    pose_row: np.ndarray
    time_s: np.ndarray
    length_mm: np.ndarray
    joints_deg: np.ndarray
    starts: np.ndarray
    counts: np.ndarray

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    def for_pose(self, row: int) -> RawPose:
        """Samples of pose-table row `row` (not plan index)."""
        s = slice(int(self.starts[row]), int(self.starts[row] + self.counts[row]))
        return RawPose(self.time_s[s], self.length_mm[s], self.joints_deg[s])


@dataclass(frozen=True)
class Event:
    """One event-log entry: time (s since epoch, UTC), kind tag (as stored), message, and
    the plan pose it is about (None: none; version-1 files: `schema.legacy_plan_index`)."""

    time_s: float
    kind: str
    message: str
    plan_index: int | None = None


@dataclass(frozen=True)
class Session:
    """A whole session file in memory (sessions are small: ~4 kB per pose with raw data).

    attributes: every root attribute as Python values. identity: the same nested dict
    `SessionWriter.create` took. config: the configuration. plan_joints_deg: (P, 6).
    poses: committed rows. raw: their raw samples. events: the log in order.
    left_open: a writer has the file open now, or was killed with it open.
    short: the file ends before the end its header records (a writer hit a full disk);
        everything committed was read and verified all the same.
    """

    path: str
    version: int
    created: str
    complete: bool
    station_version: str
    identity: dict[str, Any]
    attributes: dict[str, Any]
    config: dict[str, Any]
    plan_joints_deg: np.ndarray
    poses: PoseTable
    raw: RawSamples
    events: tuple[Event, ...] = field(default=())
    left_open: bool = False  # superblock says a writer has it open, or died with it open
    short: bool = False  # file ended before its recorded end (full disk?); committed data verified

    @property
    def n_poses(self) -> int:
        return len(self.poses)

    @property
    def done_plan_indices(self) -> frozenset[int]:
        """Plan indices that have a stored pose."""
        return frozenset(int(i) for i in self.poses.plan_index)

    @property
    def missing_plan_indices(self) -> list[int]:
        """Plan indices without a stored pose, ascending."""
        done = self.done_plan_indices
        return [i for i in range(self.plan_joints_deg.shape[0]) if i not in done]

    def record(self, row: int) -> PoseRecord:
        """Pose-table row `row` as the PoseRecord that was written (None where all NaN)."""
        p = self.poses
        raw = self.raw.for_pose(row)
        cart = p.cartesian_mm[row]
        cart_spread = p.cartesian_spread_mm[row]
        return PoseRecord(
            plan_index=int(p.plan_index[row]),
            t_start_s=float(p.t_start_s[row]),
            t_end_s=float(p.t_end_s[row]),
            joints_deg=p.joints_deg[row],
            joints_spread_deg=p.joints_spread_deg[row],
            cartesian_mm=None if np.all(np.isnan(cart)) else cart,
            cartesian_spread_mm=None if np.all(np.isnan(cart_spread)) else cart_spread,
            length_mm=float(p.length_mm[row]),
            length_spread_mm=float(p.length_spread_mm[row]),
            n_samples=int(p.n_samples[row]),
            flags=int(p.flags[row]),
            raw_time_s=raw.time_s,
            raw_length_mm=raw.length_mm,
            raw_joints_deg=None if np.all(np.isnan(raw.joints_deg)) else raw.joints_deg,
        )

    def pose_data(self) -> PoseData:
        """The poses as identification takes them (cartesian None unless every row has it)."""
        cart = self.poses.cartesian_mm
        has_cart = cart.shape[0] > 0 and bool(np.all(np.isfinite(cart)))
        reference = (self.poses.flags & schema.PoseFlag.REFERENCE) != 0
        return PoseData(
            joints_deg=self.poses.joints_deg.copy(),
            length_mm=self.poses.length_mm.copy(),
            cartesian_mm=cart.copy() if has_cart else None,
            source=self.path,
            time_s=(self.poses.t_start_s + self.poses.t_end_s) / 2.0,
            reference=reference if reference.any() else None,
        )


def read_session(path: str | Path) -> Session:
    """Load and validate the session at `path` (complete or not, even while being written).

    Raises StationError naming the file and the problem for anything that is not a
    readable session of a supported version.
    """
    return load_session(Path(path))


def read_poses(path: str | Path) -> PoseData:
    """The committed poses of a session as PoseData (`station.session.pose_files.load_poses`).

    cartesian_mm is None unless every pose has a controller-reported position.
    """
    data = load_session(Path(path)).pose_data()
    validate(data)
    return data


TRUNCATED = "truncated (shorter than its HDF5 header says)"


@dataclass
class Opened:
    """An open HDF5 file and what had to be done to open it."""

    file: h5py.File
    left_open: bool = False  # superblock status flags set: a writer has it open, or died
    short: bool = False  # the file ends before its recorded end; read zero-extended


@contextmanager
def open_h5(path: Path) -> Iterator[Opened]:
    """Open `path` read-only, turning HDF5's refusals into one-line StationErrors.

    Never modifies `path`. A file whose superblock says a SWMR writer has it open (or died
    with it open) is opened in SWMR-read mode. One left open by a plain writer, or shorter
    than the end address its superblock records (a writer that hit a full disk, or a copy
    cut short), is read from a temporary copy with the flags cleared and the missing tail
    zero-filled: the checksums then decide whether what is committed is intact. A file
    whose global heap would make HDF5 loop for ever is refused first (`global_heap`).
    """
    if not path.exists():
        raise StationError(f"{path}: no such file")
    if not path.is_file():
        raise StationError(f"{path}: not a file")
    with contextlib.ExitStack() as stack:
        try:
            size = path.stat().st_size
            with path.open("rb") as handle:
                head = handle.read(len(HDF5_MAGIC))
            block = read_superblock(path)
        except OSError as exc:
            raise StationError(f"{path}: cannot read ({exc.strerror or exc})") from None
        if size == 0:
            raise StationError(f"{path}: empty file, not a station session")
        if head == HDF5_MAGIC and size < 64:
            raise StationError(f"{path}: truncated (ends inside the HDF5 superblock)")
        left_open = block is not None and block.open_for_write
        short = block is not None and size < block.eof_address
        target = path
        if block is not None and ((left_open and not block.swmr_write) or short):
            target = Path(stack.enter_context(tempfile.TemporaryDirectory())) / path.name
            try:
                shutil.copyfile(path, target)
                clear_status_flags(target)  # also zero-extends to the recorded end
            except OSError as exc:
                raise StationError(f"{path}: cannot make a recovery copy ({exc})") from None
        _refuse_endless_heap(path, target)
        swmr = target == path and left_open
        f = _open_read(path, target, swmr=swmr)
        try:
            yield Opened(f, left_open=left_open, short=short)
        finally:
            f.close()


def _refuse_endless_heap(path: Path, target: Path) -> None:
    """Refuse, before HDF5 sees it, a file whose global heap HDF5 would parse for ever."""
    try:
        at = endless_collection(target)
    except OSError as exc:
        raise StationError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if at is not None:
        raise StationError(
            f"{path}: corrupt session file (the HDF5 global heap at byte {at} is damaged)"
        )


def _open_read(path: Path, target: Path, swmr: bool) -> h5py.File:
    try:
        return h5py.File(target, "r", locking=False, swmr=swmr)
    except OSError as exc:
        text = str(exc)
        if "signature not found" in text:
            raise StationError(f"{path}: not an HDF5 file, so not a station session") from None
        if "truncated file" in text:
            raise StationError(f"{path}: {TRUNCATED}") from None
        raise StationError(
            f"{path}: cannot open as HDF5, the file is corrupt ({_short(exc)})"
        ) from None


def _short(exc: BaseException) -> str:
    """One line of an h5py error message."""
    text = exc.args[0] if exc.args and isinstance(exc.args[0], str) else str(exc)
    return " ".join(text.split())[:200]


def _attr_value(value: Any) -> Any:
    if isinstance(value, bytes):
        return value.decode("utf-8", errors="replace")
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value


def load_session(path: Path) -> Session:
    """Implementation of `read_session` (also used by the writer to validate on resume)."""
    with open_h5(path) as opened:
        try:
            session = _load(opened.file, path)
        except (StationError, *_H5_ERRORS) as exc:
            detail = str(exc).removeprefix(f"{path}: ") if isinstance(exc, StationError) else None
            if opened.short:
                raise StationError(f"{path}: {TRUNCATED}; {detail or _short(exc)}") from None
            if detail is not None:
                raise
            raise StationError(f"{path}: corrupt session file ({_short(exc)})") from None
        return dataclasses.replace(session, left_open=opened.left_open, short=opened.short)


def _load(f: h5py.File, path: Path) -> Session:
    attrs = {key: _attr_value(f.attrs[key]) for key in f.attrs}
    if attrs.get("format") != schema.FORMAT:
        raise StationError(
            f"{path}: HDF5 file but not a station session (no format={schema.FORMAT!r})"
        )
    version = attrs.get("version")
    if not isinstance(version, int) or isinstance(version, bool):
        raise StationError(f"{path}: session has no integer format version")
    if version not in schema.SUPPORTED_VERSIONS:
        supported = ", ".join(map(str, schema.SUPPORTED_VERSIONS))
        raise StationError(
            f"{path}: session format version {version} is not supported "
            f"(this station reads {supported})"
        )
    for name in ("config", "plan/joints_deg", "committed", "poses", "raw", "events"):
        if name not in f:
            raise StationError(f"{path}: corrupt session: '{name}' is missing")

    config_text = f["config"][()]
    config_text = (
        config_text.decode("utf-8") if isinstance(config_text, bytes) else str(config_text)
    )
    if schema.text_crc(config_text) != int(f["config"].attrs.get("crc32", -1)):
        raise StationError(f"{path}: corrupt session: the configuration fails its checksum")
    config = json.loads(config_text)
    plan = np.asarray(f["plan/joints_deg"][()], dtype="<f8")
    if plan.ndim != 2 or plan.shape[1] != 6:
        raise StationError(f"{path}: corrupt session: plan is {plan.shape}, expected P x 6")
    if schema.array_crc(plan) != int(f["plan/joints_deg"].attrs.get("crc32", -1)):
        raise StationError(f"{path}: corrupt session: the plan fails its checksum")

    committed = f["committed"][()]
    n_poses, n_events = int(committed["poses"]), int(committed["events"])
    complete = bool(attrs.get("complete", False))
    poses = _read_table(f, path, "poses", schema.POSE_COLUMNS, n_poses, complete)
    n_raw = int(poses["raw_start"][-1] + poses["raw_count"][-1]) if n_poses else 0
    raw = _read_table(f, path, "raw", schema.RAW_COLUMNS, n_raw, complete)
    events = _read_table(f, path, "events", schema.event_columns(version), n_events, complete)

    _check_poses(path, poses, raw, plan.shape[0])
    log = [_event(path, events, i, version) for i in range(n_events)]

    table = PoseTable(**poses)
    identity = _identity(attrs)
    return Session(
        path=str(path),
        version=version,
        created=str(attrs.get("created", "")),
        complete=complete,
        station_version=str(attrs.get("station_version", "")),
        identity=identity,
        attributes=attrs,
        config=config,
        plan_joints_deg=plan,
        poses=table,
        raw=RawSamples(
            pose_row=raw["pose_row"],
            time_s=raw["time_s"],
            length_mm=raw["length_mm"],
            joints_deg=raw["joints_deg"],
            starts=table.raw_start,
            counts=table.raw_count,
        ),
        events=tuple(log),
    )


def _event(path: Path, events: dict, i: int, version: int) -> Event:
    """Row i of the event table, its checksum checked."""
    t, kind, message = float(events["time_s"][i]), events["kind"][i], events["message"][i]
    stored = None if version < 2 else int(events["plan_index"][i])
    if schema.event_crc(t, kind, message, stored) != int(events["crc32"][i]):
        raise StationError(f"{path}: corrupt session: event {i} fails its checksum")
    kind_text, message_text = kind.decode("utf-8"), message.decode("utf-8")
    if stored is None:
        plan_index = schema.legacy_plan_index(kind_text, message_text)
    else:
        plan_index = None if stored == schema.NO_POSE else stored
    return Event(t, kind_text, message_text, plan_index)


def _read_table(f: h5py.File, path: Path, group: str, columns, n: int, complete: bool) -> dict:
    """The first n rows of every column of `group`, checking each has at least n rows (and
    exactly n when the session was closed complete)."""
    out = {}
    for name, dtype, shape, _units in columns:
        key = f"{group}/{name}"
        if key not in f:
            raise StationError(f"{path}: corrupt session: '{key}' is missing")
        ds = f[key]
        if ds.shape[1:] != shape or ds.dtype != np.dtype(dtype):
            raise StationError(
                f"{path}: corrupt session: '{key}' has shape {ds.shape}, type {ds.dtype}"
            )
        rows = ds.shape[0]
        if rows < n or (complete and rows != n):
            raise StationError(
                f"{path}: inconsistent row counts: '{key}' has {rows} rows, {n} committed"
            )
        out[name] = ds[:n] if n else np.empty((0, *shape), dtype=dtype)
    return out


def _check_poses(path: Path, poses: dict, raw: dict, n_plan: int) -> None:
    n = poses["plan_index"].shape[0]
    if n == 0:
        return
    expected_start = np.concatenate(([0], np.cumsum(poses["raw_count"])[:-1]))
    if np.any(poses["raw_count"] < 0) or not np.array_equal(poses["raw_start"], expected_start):
        raise StationError(f"{path}: inconsistent row counts: raw sample offsets do not add up")
    plan_index = poses["plan_index"]
    if np.any(plan_index < 0) or np.any(plan_index >= n_plan):
        raise StationError(
            f"{path}: corrupt session: a plan index lies outside the {n_plan}-pose plan"
        )
    if np.unique(plan_index).shape[0] != n:
        raise StationError(f"{path}: corrupt session: a plan pose is stored twice")
    for row in range(n):
        s = slice(
            int(poses["raw_start"][row]), int(poses["raw_start"][row] + poses["raw_count"][row])
        )
        values = {name: poses[name][row] for name in poses}
        samples = {name: raw[name][s] for name in raw}
        if schema.pose_crc(values, samples) != int(poses["crc32"][row]):
            raise StationError(
                f"{path}: corrupt session: pose row {row} (plan pose {int(plan_index[row])}) "
                "fails its checksum"
            )
        if np.any(samples["pose_row"] != row):
            raise StationError(f"{path}: inconsistent row counts: raw samples of pose row {row}")


def _identity(attrs: dict[str, Any]) -> dict[str, Any]:
    identity: dict[str, Any] = {}
    for group, fields in schema.IDENTITY_FIELDS.items():
        identity[group] = {}
        for name in fields:
            value = attrs.get(f"{group}_{name}", "")
            if name == "register_map":
                try:
                    value = json.loads(value) if value else {}
                except ValueError:
                    value = {}
            identity[group][name] = value
    identity["operator"] = attrs.get("operator", "")
    return identity
