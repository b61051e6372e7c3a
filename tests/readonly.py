"""Run the `station` CLI with one folder read-only, as a user whose output folder is not
writable would meet it.

Not root: the folder is made 0o555 for the run. Root writes through file permissions, so
the folder is mounted read-only instead, in a mount namespace of the command's own
(`unshare -m`: a read-only bind mount of the folder on itself, gone when the command ends).
Where neither makes it read-only, the test is skipped with the reason.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.cli import ROOT

NOT_READ_ONLY = 97  # the namespace's probe could write: no read-only folder here

SCRIPT = ('mount --bind "$0" "$0" && mount -o remount,bind,ro "$0" "$0" || exit 96; '
          f'touch "$0/.probe" 2>/dev/null && exit {NOT_READ_ONLY}; exec "$@"')


def station_read_only(folder: Path, *args: str | Path, timeout: float = 300
                      ) -> subprocess.CompletedProcess:
    """`station ARGS...` with `folder` read-only (module docstring)."""
    command = [sys.executable, "-m", "station.cli", *map(str, args)]
    if os.geteuid() != 0:
        folder.chmod(0o555)
        try:
            return subprocess.run(command, capture_output=True, text=True, timeout=timeout,
                                  cwd=ROOT)
        finally:
            folder.chmod(0o755)
    if shutil.which("unshare") is None:
        pytest.skip("running as root without unshare(1): no read-only folder can be made")
    result = subprocess.run(["unshare", "-m", "sh", "-c", SCRIPT, str(folder), *command],
                            capture_output=True, text=True, timeout=timeout, cwd=ROOT)
    if result.returncode in (96, NOT_READ_ONLY):
        pytest.skip(f"cannot mount {folder} read-only here: {result.stderr.strip()[:200]}")
    return result
