"""`station --help` and every subcommand's parser load none of the heavy libraries: the
command modules import their steps through lazy package faces (drivers/lazy_face.py), so
a module-level import is free until a command runs."""

from __future__ import annotations

import subprocess
import sys

from tests.conftest import ROOT

HEAVY = ("numpy", "scipy", "h5py", "textual", "pymodbus", "serial", "httpx", "matplotlib",
         "filterpy", "psycopg", "reportlab", "pypdf")

PROBE = f"""
import sys
from station.cli import build_parser
build_parser().format_help()
print(" ".join(sorted(m for m in {HEAVY!r} if m in sys.modules)))
"""


def test_the_parsers_load_no_heavy_library():
    done = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          cwd=ROOT, timeout=60, check=True)
    assert done.stdout.strip() == ""
