"""Opening a file with the system's viewer (the certificate's PDF), where there is one.

Linux desktops have `xdg-open`, macOS `open`; a cell PC without a desktop has neither,
and the TUI then says where the file is instead. The viewer is started detached: the TUI
does not wait for it, and its output does not reach the terminal the TUI draws on.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

from station.errors import StationError

VIEWERS = ("xdg-open", "open")


def system_viewer() -> str | None:
    """The viewer command found on PATH, or None."""
    if sys.platform == "darwin" and shutil.which("open"):
        return "open"
    return next((v for v in VIEWERS if shutil.which(v)), None)


def open_with_viewer(path: Path) -> str:
    """Start the system viewer on `path`; its name. StationError when the file or a
    viewer is missing (saying where the file is)."""
    if not Path(path).is_file():
        raise StationError(f"{path}: no such file")
    viewer = system_viewer()
    if viewer is None:
        raise StationError(f"no system viewer (xdg-open) on this computer: open {path} "
                           "yourself")
    try:
        subprocess.Popen([viewer, str(path)], stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    except OSError as exc:
        raise StationError(f"{viewer} {path}: {exc.strerror or exc}") from None
    return viewer
