"""What differs between the registry's two databases, in one place (plain DB-API).

The store (`store.py`) writes its SQL once, with `:name` placeholders and the types both
databases accept; a `Dialect` supplies the rest:

  connect        sqlite3 (standard library) for a file, psycopg 3 for a PostgreSQL server;
                 both in autocommit, with transactions opened explicitly (`transaction`)
  placeholders   sqlite3 takes `:name` as written; psycopg wants `%(name)s`
  id column      INTEGER PRIMARY KEY (SQLite's rowid) or SERIAL
  new row's id   the cursor's lastrowid, or INSERT ... RETURNING id
  errors         sqlite3.Error or psycopg.Error, caught as `Dialect.error`
  schema         which tables exist; creating them is serialised by the write lock
                 (SQLite) or a transaction-scoped advisory lock (PostgreSQL, whose
                 concurrent CREATE TABLE IF NOT EXISTS can collide)

A write transaction in SQLite starts with BEGIN IMMEDIATE: it takes the write lock at once
and waits for it up to the connection's timeout, so two writers queue instead of one
failing when it upgrades a read lock. Neither driver is imported before it is needed
(psycopg only for a server; the history of a cell costs nothing to open).
"""

from __future__ import annotations

import re
import sqlite3
from collections.abc import Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from station.errors import StationError
from station.registry.location import RegistryLocation

NAMED_PLACEHOLDER = re.compile(r"(?<![:\w]):(\w+)")
SCHEMA_LOCK_KEY = 0x57A710  # PostgreSQL advisory lock of the registry's schema creation


@dataclass(frozen=True)
class Dialect:
    """One database's DB-API driver and its differences from the other (module docstring)."""

    name: str  # "sqlite" | "postgresql"
    id_column: str
    error: type[Exception]
    tables_sql: str  # the names of the tables that exist, one per row
    schema_lock_sql: str = ""  # run first in the transaction that creates the schema

    def sql(self, text: str) -> str:
        """The store's `:name` placeholders in this driver's style."""
        return text if self.name == "sqlite" else NAMED_PLACEHOLDER.sub(r"%(\1)s", text)

    @contextmanager
    def transaction(self, conn: Any) -> Iterator[None]:
        """One transaction: committed when the block ends, rolled back if it raises."""
        if self.name == "postgresql":
            with conn.transaction():
                yield
            return
        conn.execute("BEGIN IMMEDIATE")
        try:
            yield
        except BaseException:
            conn.execute("ROLLBACK")
            raise
        conn.execute("COMMIT")

    def insert_id(self, conn: Any, text: str, params: Mapping[str, Any]) -> int:
        """Run an INSERT into a table with an `id` column; return the new row's id."""
        if self.name == "postgresql":
            return int(conn.execute(self.sql(text + " RETURNING id"), params).fetchone()[0])
        return int(conn.execute(text, params).lastrowid)


def rows(cursor: Any) -> list[dict[str, Any]]:
    """A cursor's result as dicts by column name (the same for both drivers)."""
    names = [d[0] for d in cursor.description]
    return [dict(zip(names, row, strict=True)) for row in cursor.fetchall()]


def execute_many(conn: Any, dialect: Dialect, text: str,
                 params: Sequence[Mapping[str, Any]]) -> None:
    conn.cursor().executemany(dialect.sql(text), params)


def connect(location: RegistryLocation, lock_timeout_s: float) -> tuple[Any, Dialect]:
    """An autocommit connection to the registry and its dialect; StationError if the
    database cannot be reached (the message names it, never its password)."""
    if location.dialect == "sqlite":
        return _connect_sqlite(Path(location.shown), lock_timeout_s, location.default)
    return _connect_postgresql(location)


def _connect_sqlite(path: Path, lock_timeout_s: float, default: bool) -> tuple[Any, Dialect]:
    """An SQLite file; its folder is created only at the default location (a folder that
    does not exist elsewhere is a mistyped path, not a new history)."""
    if not default and not path.parent.is_dir():
        raise StationError(
            f"registry {path}: folder {path.parent} does not exist (a mistyped --registry or "
            "STATION_REGISTRY?); create it first for a new history")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StationError(f"registry {path}: cannot create its folder ({exc})") from None
    try:
        # autocommit (isolation_level None): transactions are opened by `transaction`;
        # the TUI opens the registry in one worker thread and may read it in another
        conn = sqlite3.connect(path, timeout=lock_timeout_s, isolation_level=None,
                               check_same_thread=False)
        conn.execute("PRAGMA foreign_keys = ON")
    except sqlite3.Error as exc:
        raise StationError(f"registry {path}: cannot open ({exc})") from None
    return conn, Dialect("sqlite", "INTEGER PRIMARY KEY", sqlite3.Error,
                         "SELECT name FROM sqlite_master WHERE type = 'table'")


def _connect_postgresql(location: RegistryLocation) -> tuple[Any, Dialect]:
    import psycopg  # 240 ms of imports: only a PostgreSQL registry loads it

    try:
        conn = psycopg.connect(location.url, password=location.password, connect_timeout=10,
                               autocommit=True)
    except psycopg.Error as exc:
        reason = " ".join(str(exc).split())[:300]
        raise StationError(f"registry {location.shown}: cannot open ({reason})") from None
    return conn, Dialect("postgresql", "SERIAL PRIMARY KEY", psycopg.Error,
                         "SELECT table_name FROM information_schema.tables "
                         "WHERE table_schema = current_schema()",
                         f"SELECT pg_advisory_xact_lock({SCHEMA_LOCK_KEY})")
