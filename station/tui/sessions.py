"""Session files for the TUI: naming a new one, the recent-sessions list, a one-line status.

The recent list is the union of the session files in the sessions directory and those
the TUI opened before (kept in `recent.json` in the state directory, newest first), so a
session collected elsewhere is found once it was opened from the file picker. Nothing
here touches the UI; everything may block on the disk, so call it from workers.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from station import session
from station.errors import StationError

MAX_RECENT = 20


def state_dir(override: Path | None = None) -> Path:
    """Where the TUI keeps its own state: override, $XDG_STATE_HOME/station, ~/.local/state."""
    if override is not None:
        return Path(override)
    base = os.environ.get("XDG_STATE_HOME") or str(Path.home() / ".local" / "state")
    return Path(base) / "station"


def slug(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9]+", "-", text).strip("-").lower() or "cell"


def new_session_path(sessions_dir: Path, cell_name: str, robot_serial: str, stamp: str) -> Path:
    """sessions_dir/<stamp>_<cell>[_<serial>].h5, with -2, -3 ... if it exists.

    stamp: e.g. "20261212-1403" (the caller's clock, so tests can fix it)."""
    parts = [stamp, slug(cell_name)] + ([slug(robot_serial)] if robot_serial.strip() else [])
    base = "_".join(parts)
    path = sessions_dir / f"{base}.h5"
    n = 2
    while path.exists():
        path = sessions_dir / f"{base}-{n}.h5"
        n += 1
    return path


@dataclass(frozen=True)
class SessionInfo:
    """One line of the recent-sessions list."""

    path: Path
    ok: bool
    complete: bool = False
    n_poses: int = 0
    n_plan: int = 0
    created: str = ""
    operator: str = ""
    robot_serial: str = ""
    error: str = ""
    purpose: str = "calibration"  # or "validation", "check": measured a calibration

    @property
    def for_identification(self) -> bool:
        """A calibration session (a validation or check session measured a calibration:
        it is not identified)."""
        return self.purpose == "calibration"

    @property
    def status(self) -> str:
        if not self.ok:
            return "unreadable"
        if self.complete:
            return "complete"
        return "incomplete"

    def line(self, created: bool = True) -> str:
        """One line for the list; created=False leaves the creation time out (snapshots)."""
        if not self.ok:
            return f"{self.path.name}: {self.error}"
        when = f"  {self.created[:16].replace('T', ' ')}" if created else ""
        kind = "" if self.for_identification else f"{self.purpose}, "
        return (f"{self.path.name}  {self.n_poses}/{self.n_plan} poses  {kind}{self.status}"
                f"{when}  {self.operator}")


def session_info(path: Path) -> SessionInfo:
    """Read a session's header figures; an unreadable file gives ok=False and the reason."""
    try:
        s = session.read_session(path)
    except StationError as exc:
        return SessionInfo(path, False, error=str(exc).removeprefix(f"{path}: "))
    return SessionInfo(path, True, s.complete, s.n_poses, int(s.plan_joints_deg.shape[0]),
                       s.created, str(s.identity.get("operator") or ""),
                       str((s.identity.get("robot") or {}).get("serial") or ""),
                       purpose=str((s.config or {}).get("purpose") or "calibration"))


def _recent_file(directory: Path) -> Path:
    return directory / "recent.json"


def remembered(directory: Path) -> list[Path]:
    """Paths from recent.json, newest first (a broken file counts as empty)."""
    try:
        doc = json.loads(_recent_file(directory).read_text(encoding="utf-8"))
        return [Path(p) for p in doc.get("sessions", []) if isinstance(p, str)]
    except (OSError, ValueError, AttributeError):
        return []


def remember(directory: Path, path: Path) -> None:
    """Put `path` first in recent.json (best effort: a read-only home must not stop work)."""
    paths = [str(Path(path).resolve())]
    paths += [str(p) for p in remembered(directory) if str(p) != paths[0]]
    try:
        directory.mkdir(parents=True, exist_ok=True)
        tmp = _recent_file(directory).with_suffix(".tmp")
        tmp.write_text(json.dumps({"sessions": paths[:MAX_RECENT]}, indent=1), encoding="utf-8")
        os.replace(tmp, _recent_file(directory))
    except OSError:
        pass


def recent_sessions(sessions_dir: Path, directory: Path) -> list[Path]:
    """Existing session files: the sessions directory (and its checks/ folder) and
    recent.json, newest first."""
    found: dict[str, Path] = {}
    for folder in (sessions_dir, sessions_dir / "checks"):  # the drift checks' sessions
        if not folder.is_dir():
            continue
        for p in folder.iterdir():
            if session.is_session_path(p) and p.is_file() and not p.name.startswith("."):
                found[str(p.resolve())] = p
    for p in remembered(directory):
        if p.is_file():
            found.setdefault(str(p.resolve()), p)

    def mtime(p: Path) -> float:
        try:
            return p.stat().st_mtime
        except OSError:
            return 0.0

    return sorted(found.values(), key=lambda p: (-mtime(p), p.name))


def check_writable(directory: Path) -> None:
    """StationError unless new session files can be written in `directory` (made if
    missing): said at once, before the plan is made, not after it."""
    try:
        directory.mkdir(parents=True, exist_ok=True)
        with tempfile.NamedTemporaryFile(dir=directory, prefix=".station-write-test-"):
            pass
    except OSError as exc:
        raise StationError(f"{directory}: the sessions folder cannot be written "
                           f"({exc.strerror or exc}); choose another with --sessions-dir"
                           ) from None


def beside_session(path: Path | None, session_path: Path | None) -> str:
    """A file beside the session named by what follows the session's name
    ("the session's .validation.json"), so that a long session name is not repeated."""
    if path is None:
        return "-"
    name = Path(path).name
    stem = session_path.stem if session_path is not None else ""
    if stem and name.startswith(stem) and len(name) > len(stem):
        return f"the session's {name[len(stem):]}"
    return name


def shown_path(text: str) -> str:
    """A file's path as the operator reads it: relative to the working folder when it is
    inside it (the sessions' folder is), else with ~ for the home folder; a URL as it is."""
    if "://" in text:
        return text
    path = Path(text)
    for base, prefix in ((Path.cwd(), ""), (Path.home(), "~/")):
        try:
            return prefix + str(path.relative_to(base))
        except ValueError:
            continue
    return text
