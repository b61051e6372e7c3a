"""`station read-indicator`: probe the drawstring indicator and print the length in mm.

Other tools script against this command, so its options and output are fixed:
plain output is the length in mm on one line (the mean when --samples > 1); --json prints
{"length_mm": float, "samples": [float, ...]}. The register map comes from --map FILE.toml
(fixtures/indicators/*.toml) or from the options, which also override single fields of a
map. An unreachable device or a wrong register map is one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import logging
import sys
from typing import TYPE_CHECKING

from drivers import indicator
from station import inputs
from station import run as steps
from station.errors import StationError

if TYPE_CHECKING:
    from drivers.indicator import RegisterMap

# option dest -> RegisterMap field; None defaults mean "from --map, else the map default"
_MAP_OPTIONS = {
    "baud": "baudrate",
    "parity": "parity",
    "stopbits": "stopbits",
    "unit": "unit",
    "function": "function",
    "register": "register",
    "format": "data_type",
    "word_order": "word_order",
    "byte_order": "byte_order",
    "scale": "scale",
    "decimal_register": "decimal_register",
}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "read-indicator",
        help="read the cable length from the Modbus RTU indicator",
        description="Read the drawstring indicator over Modbus RTU and print the length in mm.",
    )
    p.add_argument("--port", help="serial device, e.g. /dev/ttyUSB0 (default: the map's port)")
    p.add_argument("--map", metavar="MAP",
                   help="register map: generic-float32, a fixtures/indicators name or a TOML file")
    p.add_argument("--baud", type=int, help="baud rate (default 9600)")
    p.add_argument("--parity", choices=["N", "E", "O"], type=str.upper, help="default N")
    p.add_argument("--stopbits", type=int, choices=[1, 2], help="default 1")
    p.add_argument("--unit", type=int, help="Modbus unit id (default 1)")
    p.add_argument("--function", type=int, choices=[3, 4], help="3 holding / 4 input (default 3)")
    p.add_argument("--register", type=int, help="0-based register address (default 0)")
    p.add_argument("--format", choices=["float32", "int32", "uint32", "int16", "uint16"],
                   help="data type (default float32)")
    p.add_argument("--word-order", choices=["big", "little"], help="32-bit word order (big)")
    p.add_argument("--byte-order", choices=["big", "little"], help="byte order in a word (big)")
    p.add_argument("--scale", type=float, help="mm per raw unit (default 1.0)")
    p.add_argument("--decimal-register", type=int, help="register holding the decimal places")
    p.add_argument("--samples", type=int, default=1, help="number of readings (default 1)")
    p.add_argument("--interval", type=float, default=0.0, metavar="S",
                   help="seconds between readings (default: as fast as possible)")
    p.add_argument("--timeout", type=float, default=0.5, metavar="S",
                   help="reply timeout per try in s (default 0.5)")
    p.add_argument("--retries", type=int, default=3, help="retries per reading (default 3)")
    p.add_argument("--json", action="store_true", help='print {"length_mm": ..., "samples": [...]}')
    p.add_argument("--verbose", "-v", action="store_true", help="log every fault to stderr")
    p.set_defaults(run=run)


def build_register_map(args: argparse.Namespace) -> RegisterMap:
    """The RegisterMap from --map and the field options."""
    base = (inputs.register_map.resolve_register_map(args.map, "--map") if args.map
            else indicator.RegisterMap(name="command-line"))
    changes = {field: getattr(args, dest) for dest, field in _MAP_OPTIONS.items()
               if getattr(args, dest) is not None}
    return base.replace(**changes) if changes else base


def run(args: argparse.Namespace) -> int:
    if args.verbose:
        logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                            format="%(levelname)s %(name)s: %(message)s")
    if args.samples < 1:
        raise StationError(f"--samples {args.samples}: must be at least 1")
    if args.timeout <= 0:
        raise StationError(f"--timeout {args.timeout}: must be > 0")
    if args.retries < 0:
        raise StationError(f"--retries {args.retries}: must be >= 0")
    if args.interval < 0:
        raise StationError(f"--interval {args.interval}: must be >= 0")
    register_map = build_register_map(args)
    port = args.port or register_map.port
    if not port:
        raise StationError("no serial port: give --port or a map with [serial] port")
    samples = steps.read_indicator(port, register_map, samples=args.samples,
                                   interval_s=args.interval, timeout_s=args.timeout,
                                   retries=args.retries)
    length_mm = sum(samples) / len(samples)
    if args.json:
        print(json.dumps({"length_mm": length_mm, "samples": samples}))
    else:
        print(f"{length_mm:.3f}")
    return 0
