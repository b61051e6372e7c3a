"""The raw streams of a flying collection in HDF5: the joints on the controller's clock,
the cable readings on the host's clock, as recorded (no pairing, no resampling).

Layout of DIR/flying.h5 (format "station-flying", version 1; a stop-and-go session.h5 is
unchanged and keeps its own format and version, `station.session.schema`):

    /            attrs: format, version, created (UTC ISO), complete (0/1), config (JSON:
                 the cell configuration), plan (JSON: the flying plan's waypoints and times),
                 pieces (JSON: one {path_start_s, controller_start_s, started} per start
                 of the path, a restart after a kill being the second; optional),
                 clock_offset_estimate_s (the station's guess of controller minus host
                 clock, the identification's start; optional, 0), egm_clock
                 ("controller": feedBack.time, or "host": receive times; optional)
    /egm         time_s (M,) controller clock, s; joints_deg (M, 6); flange_mm (M, 3)
    /indicator   time_s (N,) host clock, s: each reading's request held by the device (its
                 request sent plus the request's wire time); length_mm (N,); reply_s (N,)
                 host clock, s: its reply's start on the line (received less the reply's
                 wire time; NaN where unknown; optional: files written before it have none)

Each dataset is chunked and resizable; `StreamWriter.append` adds a block to both streams
and flushes, so a killed collection keeps every block written before it (at most one
block, `BLOCK_S` of readings, is lost) and `resume_time_s` tells where a restarted path
picks up. Units are in each dataset's "unit" attribute, the clock in its "clock".
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from station.errors import StationError
from station.model.flight_timing import JointStream, Readings
from station.session.writer import utc_now_iso

FORMAT = "station-flying"
VERSION = 1
BLOCK_S = 1.0  # the collection appends this much of both streams at a time
_EGM = (("time_s", (), "s", "controller"), ("joints_deg", (6,), "deg", ""),
        ("flange_mm", (3,), "mm", ""))
_INDICATOR = (("time_s", (), "s", "host"), ("length_mm", (), "mm", ""),
              ("reply_s", (), "s", "host"))
_OPTIONAL = {"reply_s"}  # absent from files written before it


class StreamWriter:
    """Append both streams to a flying file (module docstring)."""

    def __init__(self, path: Path, f: h5py.File) -> None:
        self.path, self._f = path, f

    @classmethod
    def create(cls, path: str | Path, config: dict[str, Any], plan: dict[str, Any]
               ) -> StreamWriter:
        path = Path(path)
        if path.exists():
            raise StationError(f"{path}: already exists; choose another --out")
        f = h5py.File(path, "w")
        f.attrs.update({"format": FORMAT, "version": VERSION, "created": utc_now_iso(),
                        "complete": 0, "config": json.dumps(config), "plan": json.dumps(plan)})
        for group, columns in (("egm", _EGM), ("indicator", _INDICATOR)):
            g = f.create_group(group)
            for name, shape, unit, clock in columns:
                d = g.create_dataset(name, (0, *shape), maxshape=(None, *shape), dtype="<f8",
                                     chunks=(1024, *shape))
                d.attrs["unit"] = unit
                if clock:
                    d.attrs["clock"] = clock
        f.flush()
        return cls(path, f)

    @classmethod
    def resume(cls, path: str | Path) -> StreamWriter:
        """Open a flying file to append to (a restarted path), however little it holds
        (`complete` says whether anything is left); StationError (one line) for what is
        not one."""
        path = Path(path)
        try:
            f = h5py.File(path, "a")
        except OSError as exc:
            raise StationError(f"{path}: cannot open the flying collection ({exc})") from None
        try:
            _check_format(f, path)
        except BaseException:
            f.close()
            raise
        return cls(path, f)

    @property
    def complete(self) -> bool:
        return bool(self._f.attrs.get("complete", 0))

    def close_unchanged(self) -> None:
        """Close without marking the file complete or not."""
        self._f.close()

    @property
    def stored_until_s(self) -> float | None:
        """The last stored EGM sample's controller time, s; None before any."""
        times = self._f["egm"]["time_s"]
        return float(times[-1]) if times.shape[0] else None

    @property
    def pieces(self) -> list[dict[str, Any]]:
        return json.loads(self._f.attrs.get("pieces", "[]"))

    @property
    def plan(self) -> dict[str, Any]:
        return json.loads(self._f.attrs.get("plan", "{}"))

    def note_clock_offset(self, estimate_s: float, egm_clock: str) -> None:
        """Store the guess of the clocks' offset, s, and what clock the EGM times are on."""
        self._f.attrs["clock_offset_estimate_s"] = float(estimate_s)
        self._f.attrs["egm_clock"] = egm_clock
        self._f.flush()

    def start_piece(self, path_start_s: float, controller_start_s: float) -> None:
        """Record that the path (re)starts at its time path_start_s, s, at that controller
        time (`StoredStreams.pieces`)."""
        pieces = self.pieces
        pieces.append({"path_start_s": float(path_start_s),
                       "controller_start_s": float(controller_start_s), "started": utc_now_iso()})
        self._f.attrs["pieces"] = json.dumps(pieces)
        self._f.flush()

    def append(self, stream: JointStream, readings: Readings) -> None:
        """Add a block of both streams (times after those stored) and flush."""
        blocks = {"egm": {"time_s": stream.time_s, "joints_deg": stream.joints_deg,
                          "flange_mm": stream.flange_mm},
                  "indicator": {"time_s": readings.time_s, "length_mm": readings.length_mm,
                                "reply_s": (np.full(len(readings.time_s), np.nan)
                                            if readings.reply_s is None else readings.reply_s)}}
        for group, columns in blocks.items():
            for name, values in columns.items():
                if name not in self._f[group]:  # a file from before the column: without it
                    continue
                d = self._f[group][name]
                n = d.shape[0]
                d.resize(n + len(values), axis=0)
                d[n:] = values
        self._f.flush()

    def close(self, complete: bool) -> None:
        self._f.attrs["complete"] = int(complete)
        self._f.close()


@dataclass(frozen=True)
class StoredStreams:
    stream: JointStream
    readings: Readings
    complete: bool
    config: dict[str, Any]
    plan: dict[str, Any]
    pieces: tuple[dict[str, Any], ...] = ()
    clock_offset_estimate_s: float = 0.0
    egm_clock: str = "controller"

    @property
    def resume_time_s(self) -> float:
        """The controller time the stored joints reach (where a restarted path resumes)."""
        return float(self.stream.time_s[-1])


def is_flying_file(path: str | Path) -> bool:
    """Whether `path` is an HDF5 file in the flying format (anything else: False)."""
    try:
        with h5py.File(path, "r") as f:
            return f.attrs.get("format") == FORMAT
    except (OSError, ValueError):
        return False


def _check_format(f: h5py.File, path: Path) -> None:
    if f.attrs.get("format") != FORMAT:
        raise StationError(f"{path}: not a flying collection (format "
                           f"{f.attrs.get('format')!r})")
    if int(f.attrs.get("version", 0)) > VERSION:
        raise StationError(f"{path}: flying format version {f.attrs['version']} is newer "
                           f"than this station's {VERSION}")


def read_streams(path: str | Path) -> StoredStreams:
    """Read a flying file; StationError (one line) for anything that is not one."""
    path = Path(path)
    try:
        with h5py.File(path, "r") as f:
            _check_format(f, path)
            egm = {k: np.asarray(f["egm"][k]) for k, *_ in _EGM}
            ind = {k: np.asarray(f["indicator"][k]) for k, *_ in _INDICATOR
                   if k in f["indicator"] or k not in _OPTIONAL}
            complete = bool(f.attrs.get("complete", 0))
            config = json.loads(f.attrs.get("config", "{}"))
            plan = json.loads(f.attrs.get("plan", "{}"))
            pieces = tuple(json.loads(f.attrs.get("pieces", "[]")))
            estimate = float(f.attrs.get("clock_offset_estimate_s", 0.0))
            egm_clock = str(f.attrs.get("egm_clock", "controller"))
    except (OSError, KeyError, ValueError) as exc:
        raise StationError(f"{path}: cannot read the flying collection ({exc})") from None
    try:
        stream = JointStream(egm["time_s"], egm["joints_deg"], egm["flange_mm"])
        reply = ind.get("reply_s")
        if reply is not None and (reply.shape != ind["time_s"].shape
                                  or not np.isfinite(reply).any()):
            reply = None
        readings = Readings(ind["time_s"], ind["length_mm"], reply)
    except ValueError as exc:
        raise StationError(f"{path}: {exc}") from None
    return StoredStreams(stream, readings, complete, config, plan, pieces, estimate, egm_clock)
