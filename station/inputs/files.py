"""Bounded reads of small files and output paths checked before any work starts.

A small file (a cell TOML, a register map, a calibration or certificate JSON) is read
with a size cap, and only if it is a regular file: `/dev/urandom`, a FIFO or a folder
given where a file belongs is refused at once instead of hanging or filling memory.
Outputs are checked before the work that produces them: the folder must exist and be
writable, and the path must not be a folder.
"""

from __future__ import annotations

import os
import stat
import tempfile
from pathlib import Path

from station.errors import StationError

MAX_CONFIG_BYTES = 1 << 20  # a cell TOML or register map is a few KiB
MAX_JSON_BYTES = 64 << 20  # a calibration JSON of 100,000 poses' residuals stays below this

_MAGIC = {  # what a wrong file usually is, by its first bytes
    b"%PDF": "a PDF document",
    b"\x89HDF": "an HDF5 file (a session?)",
    b"PK\x03\x04": "a ZIP archive",
}


def read_small_bytes(path: str | Path, what: str, max_bytes: int = MAX_CONFIG_BYTES) -> bytes:
    """The bytes of the regular file `path`, at most `max_bytes`; StationError otherwise."""
    path = Path(path)
    try:
        info = path.stat()
    except FileNotFoundError:
        raise StationError(f"{path}: no such file (expected {what})") from None
    except OSError as exc:
        raise StationError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if stat.S_ISDIR(info.st_mode):
        raise StationError(f"{path}: is a folder, expected {what}")
    if not stat.S_ISREG(info.st_mode):
        raise StationError(f"{path}: not a regular file, expected {what}")
    if info.st_size > max_bytes:
        raise StationError(
            f"{path}: {info.st_size} bytes is too large for {what} (at most {max_bytes})"
        )
    try:
        with path.open("rb") as handle:
            data = handle.read(max_bytes + 1)
    except OSError as exc:
        raise StationError(f"{path}: cannot read ({exc.strerror or exc})") from None
    if len(data) > max_bytes:
        raise StationError(f"{path}: too large for {what} (more than {max_bytes} bytes)")
    return data


def read_small_text(path: str | Path, what: str, max_bytes: int = MAX_CONFIG_BYTES) -> str:
    """`read_small_bytes` decoded as UTF-8; a binary file is named for what it looks like."""
    data = read_small_bytes(path, what, max_bytes)
    for magic, kind in _MAGIC.items():
        if data.startswith(magic):
            raise StationError(f"{path}: this is {kind}, expected {what}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise StationError(
            f"{path}: not UTF-8 text (byte {exc.start}), expected {what}"
        ) from None


def check_output_file(path: str | Path, what: str) -> Path:
    """Check, before any work, that `path` can be written as a new or replaced file."""
    path = Path(path)
    if path.is_dir():
        raise StationError(f"{path}: is a folder; give the {what} a file name")
    _check_folder(path.parent, path, what)
    if path.exists() and not os.access(path, os.W_OK):
        raise StationError(f"{path}: not writable (the {what} cannot replace it)")
    return path


def check_output_dir(path: str | Path, what: str) -> Path:
    """Check, before any work, that `path` is a folder or can be made one."""
    path = Path(path)
    if path.exists():
        if not path.is_dir():
            raise StationError(f"{path}: is a file, expected a folder for the {what}")
        if not _writable(path):
            raise StationError(f"{path}: folder not writable (needed for the {what})")
        return path
    _check_folder(path.parent, path, what)
    return path


def _check_folder(folder: Path, path: Path, what: str) -> None:
    folder = folder if str(folder) else Path(".")
    if not folder.exists():
        raise StationError(f"{path}: folder {folder} does not exist (for the {what})")
    if not folder.is_dir():
        raise StationError(f"{path}: {folder} is not a folder (for the {what})")
    if not _writable(folder):
        raise StationError(f"{path}: folder {folder} is not writable (for the {what})")


def _writable(folder: Path) -> bool:
    """Whether a file can be created in `folder`: asked of the system, then tried (a
    read-only mount, or a folder only root may write, can pass `os.access` for root)."""
    if not os.access(folder, os.W_OK | os.X_OK):
        return False
    try:
        with tempfile.TemporaryFile(dir=folder, prefix=".station-probe-"):
            return True
    except OSError:
        return False
