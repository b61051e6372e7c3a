"""The calibration registry: every certificate and drift check the station wrote, in one
database (SQLite or PostgreSQL through plain DB-API: one schema and one code path, the two
dialects' differences in `dialects.py`).

Tables:
  entries          one row per certificate or check: when, which robot, method, model,
                   figures, verdict, the calibration digest, details as JSON
  entry_files      the files of an entry with their SHA-256 (certificate.json/.pdf,
                   calibration.json, the session)
  current          per robot serial, the certificate chosen as the current calibration
                   (`station history --make-current ID`: rolling back is choosing another)
  file_moves       where a recorded file went when `--force` archived it (the entry and
                   its files stay as recorded: rows are only ever added)
  reference_poses  per calibration digest, the drift check's reference poses, chosen once

The current calibration of a robot is its latest PASS certificate, unless
`--make-current` chose another after it: recording a PASS certificate ends that choice.

An entry and its files are written in one transaction: a writer killed at any moment leaves
the entry complete or absent. Two writers at once both land (SQLite waits on its lock for
up to LOCK_TIMEOUT_S; PostgreSQL serialises the inserts itself).
"""

from __future__ import annotations

import datetime as dt
import json
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from station.errors import StationError
from station.registry.dialects import Dialect, connect, execute_many, rows
from station.registry.location import RegistryLocation

LOCK_TIMEOUT_S = 60.0
KINDS = ("certificate", "check")

ENTRY_COLUMNS = (
    ("kind", "VARCHAR(16) NOT NULL"),
    ("recorded_utc", "VARCHAR(32) NOT NULL"),
    ("measured_utc", "VARCHAR(32)"),
    ("robot_serial", "VARCHAR(128) NOT NULL"),
    ("controller", "VARCHAR(256) NOT NULL"),
    ("method", "VARCHAR(32) NOT NULL"),
    ("model", "VARCHAR(32) NOT NULL"),
    ("verdict", "VARCHAR(16) NOT NULL"),
    ("rmse_mm", "DOUBLE PRECISION"),
    ("max_mm", "DOUBLE PRECISION"),
    ("threshold_mm", "DOUBLE PRECISION"),
    ("certificate_id", "VARCHAR(64)"),
    ("calibration_digest", "VARCHAR(64) NOT NULL"),
    ("station_version", "VARCHAR(32) NOT NULL"),
    ("n_files", "INTEGER NOT NULL"),
    ("detail", "TEXT NOT NULL"),
)
TABLES = {"entries", "entry_files", "current", "file_moves", "reference_poses"}
ENTRY_FIELDS = tuple(name for name, _ in ENTRY_COLUMNS if name != "n_files")


def schema(id_column: str) -> list[str]:
    """The tables (module docstring), created if missing; `id_column` is the dialect's."""
    entry_columns = ",\n  ".join(f"{name} {kind}" for name, kind in ENTRY_COLUMNS)
    return [
        f"CREATE TABLE IF NOT EXISTS entries (\n  id {id_column},\n  {entry_columns})",
        "CREATE INDEX IF NOT EXISTS entries_robot ON entries (robot_serial, id)",
        "CREATE TABLE IF NOT EXISTS entry_files (\n"
        "  entry_id INTEGER NOT NULL REFERENCES entries (id),\n"
        "  name VARCHAR(128) NOT NULL,\n  path TEXT NOT NULL,\n"
        "  sha256 VARCHAR(64) NOT NULL,\n  size_bytes BIGINT NOT NULL,\n"
        "  PRIMARY KEY (entry_id, name))",
        "CREATE TABLE IF NOT EXISTS current (\n"
        "  robot_serial VARCHAR(128) PRIMARY KEY,\n"
        "  entry_id INTEGER NOT NULL REFERENCES entries (id),\n"
        "  set_utc VARCHAR(32) NOT NULL)",
        f"CREATE TABLE IF NOT EXISTS file_moves (\n  id {id_column},\n"
        "  entry_id INTEGER NOT NULL REFERENCES entries (id),\n"
        "  name VARCHAR(128) NOT NULL,\n  path TEXT NOT NULL,\n"
        "  moved_utc VARCHAR(32) NOT NULL)",
        "CREATE TABLE IF NOT EXISTS reference_poses (\n"
        "  calibration_digest VARCHAR(64) PRIMARY KEY,\n"
        "  joints_deg TEXT NOT NULL,\n"  # JSON (N, 6)
        "  created_utc VARCHAR(32) NOT NULL)",
    ]


def now_utc() -> str:
    return dt.datetime.now(dt.UTC).isoformat(timespec="seconds").replace("+00:00", "Z")


class Registry:
    """An open registry. `Registry.open(location)` creates the schema if it is missing."""

    def __init__(self, location: RegistryLocation, conn: Any, dialect: Dialect) -> None:
        self.location = location
        self.conn = conn
        self.dialect = dialect

    @classmethod
    def open(cls, location: RegistryLocation) -> Registry:
        registry = cls(location, *connect(location, LOCK_TIMEOUT_S))
        try:
            with registry._errors("open"):
                registry._create_schema()
        except StationError:
            registry.close()
            raise
        return registry

    @classmethod
    def check_writable(cls, location: RegistryLocation) -> None:
        """Before any work: the registry opens (its schema made if missing) and takes a
        write (a transaction that inserts nothing); StationError naming it otherwise."""
        with cls.open(location) as registry:
            registry.probe_write()

    def probe_write(self) -> None:
        """A write this registry would take, tried without inserting anything."""
        with self._errors("write"):
            if self.dialect.name == "postgresql":
                allowed = self.conn.execute(
                    "SELECT has_table_privilege(current_user, 'entries', 'INSERT')").fetchone()
                if not allowed or not allowed[0]:
                    raise StationError(f"registry {self.location.shown}: this user may not "
                                       "add entries")
                return
            self.conn.execute("BEGIN IMMEDIATE")
            self.conn.execute("ROLLBACK")

    def _create_schema(self) -> None:
        """Create the missing tables. A registry that has them is only read (a read-only
        file opens); creating is one transaction under the dialect's schema lock, so two
        stations opening a new registry at once both succeed."""
        if self._table_names() >= TABLES:
            return
        with self.dialect.transaction(self.conn):
            if self.dialect.schema_lock_sql:
                self.conn.execute(self.dialect.schema_lock_sql)
            for statement in schema(self.dialect.id_column):
                self.conn.execute(statement)

    def _table_names(self) -> set[str]:
        return {row[0] for row in self.conn.execute(self.dialect.tables_sql).fetchall()}

    def close(self) -> None:
        self.conn.close()

    def __enter__(self) -> Registry:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    @contextmanager
    def _errors(self, what: str) -> Iterator[None]:
        try:
            yield
        except self.dialect.error as exc:
            reason = " ".join(str(exc).split())[:300]
            raise StationError(f"registry {self.location.shown}: cannot {what} ({reason})") \
                from None

    def _query(self, text: str, params: dict[str, Any] | None = None) -> list[dict[str, Any]]:
        return rows(self.conn.execute(self.dialect.sql(text), params or {}))

    # -- writing ---------------------------------------------------------------------------
    def record(self, entry: dict[str, Any], files: list[dict[str, Any]],
               on_before_commit: Callable[[], None] | None = None,
               moves: Sequence[tuple[Path, Path, str]] = ()) -> int:
        """Insert one entry and its files in one transaction; return its id. A PASS
        certificate becomes its robot's current calibration (it ends a --make-current
        choice). `moves`: (old path, new path, SHA-256) of recorded files that --force
        archived to make room for this entry (`record_moves`), in the same transaction.
        `on_before_commit` runs inside the transaction, after the inserts (tests kill the
        writer there)."""
        if entry.get("kind") not in KINDS:
            raise StationError(f"registry entry kind must be one of {KINDS}")
        row = {k: entry.get(k) for k in ENTRY_FIELDS}
        row["detail"] = json.dumps(entry.get("detail") or {}, sort_keys=True)
        row["n_files"] = len(files)
        names = ", ".join(row)
        values = ", ".join(f":{k}" for k in row)
        with self._errors("record the entry"), self.dialect.transaction(self.conn):
            entry_id = self.dialect.insert_id(
                self.conn, f"INSERT INTO entries ({names}) VALUES ({values})", row)
            if files:
                execute_many(self.conn, self.dialect,
                             "INSERT INTO entry_files (entry_id, name, path, sha256, size_bytes) "
                             "VALUES (:entry_id, :name, :path, :sha256, :size_bytes)",
                             [{"entry_id": entry_id, "name": f["name"], "path": f["path"],
                               "sha256": f["sha256"], "size_bytes": int(f["size_bytes"])}
                              for f in files])
            self._record_moves(moves)
            if row["kind"] == "certificate" and row["verdict"] == "PASS":
                self.conn.execute(self.dialect.sql(
                    "DELETE FROM current WHERE robot_serial = :serial"),
                    {"serial": row["robot_serial"]})
            if on_before_commit is not None:
                on_before_commit()
        return entry_id

    def record_moves(self, moves: Sequence[tuple[Path, Path, str]]) -> None:
        """`_record_moves` in a transaction of its own (files archived with no new entry:
        `station run --force` moving an old run folder aside)."""
        with self._errors("record where the archived files went"), \
                self.dialect.transaction(self.conn):
            self._record_moves(moves)

    def _record_moves(self, moves: Sequence[tuple[Path, Path, str]]) -> None:
        """Note where archived files went, for every entry that recorded them (same path
        and SHA-256, or already moved there), inside the caller's transaction."""
        for old, new, sha256 in moves:
            old_path = str(Path(old).resolve())
            found = self._query(
                "SELECT f.entry_id, f.name FROM entry_files f WHERE f.sha256 = :sha AND "
                "(f.path = :old OR EXISTS (SELECT 1 FROM file_moves m WHERE m.entry_id = "
                "f.entry_id AND m.name = f.name AND m.path = :old))",
                {"sha": sha256, "old": old_path})
            for hit in found:
                self.conn.execute(self.dialect.sql(
                    "INSERT INTO file_moves (entry_id, name, path, moved_utc) "
                    "VALUES (:entry_id, :name, :path, :moved_utc)"),
                    {"entry_id": hit["entry_id"], "name": hit["name"],
                     "path": str(Path(new).resolve()), "moved_utc": now_utc()})

    def make_current(self, entry_id: int) -> dict[str, Any]:
        """Make certificate `entry_id` the current calibration of its robot."""
        chosen = self.entry(entry_id)
        if chosen["kind"] != "certificate":
            raise StationError(f"registry entry {entry_id} is a {chosen['kind']}, not a "
                               "certificate: only a calibration can be current")
        serial = chosen["robot_serial"]
        with self._errors("set the current calibration"), self.dialect.transaction(self.conn):
            self.conn.execute(self.dialect.sql(
                "DELETE FROM current WHERE robot_serial = :serial"), {"serial": serial})
            self.conn.execute(self.dialect.sql(
                "INSERT INTO current (robot_serial, entry_id, set_utc) "
                "VALUES (:serial, :entry_id, :set_utc)"),
                {"serial": serial, "entry_id": entry_id, "set_utc": now_utc()})
        return chosen

    def save_reference_poses(self, digest: str, joints_deg: np.ndarray) -> np.ndarray:
        """Store the reference poses of a calibration unless it has some; return the stored."""
        stored = self.reference_poses(digest)
        if stored is not None:
            return stored
        doc = json.dumps(np.asarray(joints_deg, float).tolist())
        try:
            with self.dialect.transaction(self.conn):
                self.conn.execute(self.dialect.sql(
                    "INSERT INTO reference_poses (calibration_digest, joints_deg, created_utc) "
                    "VALUES (:digest, :joints_deg, :created_utc)"),
                    {"digest": digest, "joints_deg": doc, "created_utc": now_utc()})
        except self.dialect.error:  # another check stored them first: use those
            pass
        stored = self.reference_poses(digest)
        if stored is None:
            raise StationError(f"registry {self.location.shown}: cannot store reference poses")
        return stored

    # -- reading ---------------------------------------------------------------------------
    def entries(self, robot_serial: str | None = None, kind: str | None = None
                ) -> list[dict[str, Any]]:
        """Entries in the order they were recorded (oldest first)."""
        where = [f"{name} = :{name}" for name, value in
                 (("robot_serial", robot_serial), ("kind", kind)) if value is not None]
        clause = f" WHERE {' AND '.join(where)}" if where else ""
        with self._errors("read the history"):
            found = self._query(f"SELECT * FROM entries{clause} ORDER BY id",
                                {"robot_serial": robot_serial, "kind": kind})
        currents = set(self._current_ids().values())
        return [self._entry(r, r["id"] in currents) for r in found]

    def _current_ids(self, robot_serial: str | None = None) -> dict[str, int]:
        """Per robot serial, the id of its current calibration (module docstring): the
        --make-current choice, else its latest PASS certificate."""
        where = "" if robot_serial is None else " AND robot_serial = :serial"
        with self._errors("read the current calibration"):
            chosen = self._query("SELECT robot_serial, entry_id FROM current"
                                 + ("" if robot_serial is None
                                    else " WHERE robot_serial = :serial"),
                                 {"serial": robot_serial})
            latest = self._query("SELECT robot_serial, MAX(id) AS id FROM entries WHERE "
                                 f"kind = 'certificate' AND verdict = 'PASS'{where} "
                                 "GROUP BY robot_serial", {"serial": robot_serial})
        current = {r["robot_serial"]: int(r["id"]) for r in latest}
        current.update({r["robot_serial"]: int(r["entry_id"]) for r in chosen})
        return current

    def entry(self, entry_id: int) -> dict[str, Any]:
        """One entry with its files; StationError if there is none with that id."""
        key = {"id": int(entry_id)}
        with self._errors("read the entry"):
            found = self._query("SELECT * FROM entries WHERE id = :id", key)
            if not found:
                raise StationError(f"registry {self.location.shown}: no entry {entry_id}")
            files = self._query("SELECT name, path, sha256, size_bytes FROM entry_files "
                                "WHERE entry_id = :id ORDER BY name", key)
            moves = self._query("SELECT name, path, moved_utc FROM file_moves "
                                "WHERE entry_id = :id ORDER BY id", key)
        serial = found[0]["robot_serial"]
        out = self._entry(found[0], self._current_ids(serial).get(serial) == int(entry_id))
        for move in moves:  # the latest move of a file says where it is now
            for f in files:
                if f["name"] == move["name"]:
                    f.setdefault("recorded_path", f["path"])
                    f.update(path=move["path"], archived_utc=move["moved_utc"])
        out["files"] = files
        return out

    def current(self, robot_serial: str) -> dict[str, Any] | None:
        """The robot's current calibration (module docstring); None if it has none."""
        chosen = self._current_ids(robot_serial).get(robot_serial)
        return None if chosen is None else self.entry(chosen)

    def reference_poses(self, digest: str) -> np.ndarray | None:
        with self._errors("read reference poses"):
            found = self._query("SELECT joints_deg FROM reference_poses "
                                "WHERE calibration_digest = :digest", {"digest": digest})
        return None if not found else np.array(json.loads(found[0]["joints_deg"]), float)

    @staticmethod
    def _entry(row: dict[str, Any], is_current: bool) -> dict[str, Any]:
        row["detail"] = json.loads(row["detail"] or "{}")
        row["current"] = bool(is_current)
        return row
