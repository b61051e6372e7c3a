"""Where the calibration registry is: one URL, from the first of these that gives one.

  1. `--registry URL` on the command line (a plain path means an SQLite file);
  2. the environment variable STATION_REGISTRY;
  3. the cell configuration's `[registry] url`;
  4. an SQLite file in the user's data folder: $XDG_DATA_HOME/station/registry.sqlite
     (default ~/.local/share/station/registry.sqlite).

An SQLite file named by 1-3 must be in a folder that exists (a mistyped path is exit 2,
not a new empty history); only the default location's folder is created.

Several cells that share one history use a PostgreSQL server, `postgresql://user@host/db`:
never an SQLite file on a network share (SQLite's documentation warns that its file
locking is unreliable there). The password is never in the URL or the config: it comes from
the environment variable named by `[registry] password_env` (default
STATION_REGISTRY_PASSWORD), as the RWS password does.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import SplitResult, urlsplit, urlunsplit

from station.errors import StationError

ENV_URL = "STATION_REGISTRY"
PASSWORD_ENV = "STATION_REGISTRY_PASSWORD"
DEFAULT_FILE = "registry.sqlite"


@dataclass(frozen=True)
class RegistryLocation:
    """A resolved registry: what the driver connects to (an SQLite file's path, or a
    PostgreSQL URL without the password), the password kept apart, and how to name it
    in messages."""

    url: str  # sqlite:///PATH, or postgresql://user@host:port/db (no password)
    shown: str  # for people: the file's path, or the URL
    dialect: str  # "sqlite" | "postgresql"
    password: str | None = field(default=None, repr=False)  # PostgreSQL: from password_env
    default: bool = False  # the user's data folder (its folder is created when missing)


def user_data_dir() -> Path:
    base = os.environ.get("XDG_DATA_HOME") or str(Path.home() / ".local" / "share")
    return Path(base) / "station"


def resolve(given: str | None = None, *, config_url: str = "",
            password_env: str = PASSWORD_ENV) -> RegistryLocation:
    """The registry to use (see the module docstring for the order)."""
    text = given or os.environ.get(ENV_URL) or config_url
    if not text:
        return _sqlite(user_data_dir() / DEFAULT_FILE, default=True)
    return parse(text, password_env=password_env)


def parse(text: str, *, password_env: str = PASSWORD_ENV) -> RegistryLocation:
    """A registry URL or path as a RegistryLocation; StationError if it is neither.

    sqlite:///relative/path and sqlite:////absolute/path as SQLAlchemy spells them;
    postgresql://, postgres:// and postgresql+DRIVER:// all mean psycopg 3."""
    if "://" not in text:
        return _sqlite(Path(text))
    try:
        url = urlsplit(text)
        password = url.password
        url.port  # noqa: B018 - a malformed port raises here
    except ValueError:
        raise StationError(f"registry {text!r}: not a database URL or a path") from None
    backend = url.scheme.split("+", 1)[0].lower()
    if backend == "sqlite":
        if not url.path.strip("/"):
            raise StationError(f"registry {text!r}: an SQLite URL names a file: sqlite:///PATH")
        return _sqlite(Path(url.path[1:]))
    if backend not in ("postgresql", "postgres"):
        raise StationError(
            f"registry {_without_password(url)}: only SQLite (a path or sqlite:///PATH) and "
            "PostgreSQL (postgresql://...) are supported")
    if password is not None:
        raise StationError(
            f"registry {_without_password(url)}: never put the password in the URL; set the "
            f"environment variable {password_env}")
    shown = urlunsplit(("postgresql", url.netloc, url.path, url.query, ""))
    password = os.environ.get(password_env) if password_env else None
    return RegistryLocation(shown, shown, "postgresql", password or None)


def _without_password(url: SplitResult) -> str:
    netloc = url.netloc
    if url.password is not None:
        netloc = f"{url.username}:***@{netloc.rsplit('@', 1)[-1]}"
    return urlunsplit((url.scheme, netloc, url.path, url.query, ""))


def _sqlite(path: Path, default: bool = False) -> RegistryLocation:
    path = path.expanduser().resolve()
    return RegistryLocation(f"sqlite:///{path}", str(path), "sqlite", default=default)
