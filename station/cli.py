"""`station` command line.

Subcommands live in `station/commands/`, one module each (see that package's docstring).
Exit codes (a contract scripts gate on; README "Exit codes"): 0 done; 1 done, but the
result fails its criteria (a FAIL or INCOMPLETE certificate, a stopped collection, a
verify mismatch, ...); 2 bad input or a device error: any `StationError` or driver
`DeviceError` (their root, `drivers.errors.ActionableError`), as one line on stderr,
and argparse's usage errors; 3 a bug in the station (with its traceback); 130 Ctrl-C.
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys
import traceback
from collections.abc import Sequence

from drivers.errors import ActionableError
from station import __version__, commands

EXIT_DONE, EXIT_FAILS_CRITERIA, EXIT_BAD_INPUT, EXIT_BUG = 0, 1, 2, 3
# The station's matrices are a few hundred rows: a BLAS thread pool only adds its start-up
# and its contention with the devices' threads, and one thread gives the same bits on every
# machine (a certificate verified elsewhere computes what it was issued with). Set before
# numpy loads, which is when a command runs (the parsers import none: tests/unit/
# test_start_up.py); a value the user set is kept.
ONE_BLAS_THREAD = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="station",
        description="Robot calibration station (drawstring sensor, ABB IRB 120).",
    )
    parser.add_argument("--version", action="version", version=f"station {__version__}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for module_info in sorted(pkgutil.iter_modules(commands.__path__), key=lambda m: m.name):
        module = importlib.import_module(f"{commands.__name__}.{module_info.name}")
        module.register(subparsers)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    for variable in ONE_BLAS_THREAD:
        os.environ.setdefault(variable, "1")
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.run(args) or 0)
    except ActionableError as exc:  # StationError, DeviceError: one line
        print(f"station: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print("station: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and the like: not an error
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())  # no flush error at exit
        return 0
    except Exception as exc:  # a bug: not "done" (0, 1) and not the user's input (2)
        traceback.print_exc()
        print(f"station: internal error ({type(exc).__name__}): this is a bug in the station; "
              f"the traceback above helps to fix it", file=sys.stderr)
        return EXIT_BUG


if __name__ == "__main__":
    sys.exit(main())
