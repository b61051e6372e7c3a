"""`station read-joints`: probe the robot controller and print joints (deg) and flange (mm).

Other tools script against this command, so its options and output are fixed:

    station read-joints --rws URL [--rw 6|7] [--user U] [--password P] [--insecure]
                        [--ca-file PEM] [--timeout S] [--json]
    station read-joints --egm-port PORT [--egm-host H] [--egm-window S] [--json]

--json prints {"joints_deg": [6 floats], "cartesian_mm": [3 floats]} (EGM adds
"rate_hz"); without it one readable line. RobotWare 7 is assumed for https:// URLs and 6
for http:// unless --rw says otherwise. The password comes from --password, else the
STATION_RWS_PASSWORD environment variable, else the RobotWare default. An unreachable
controller or wrong credentials is one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

from station import run as steps
from station.errors import StationError

if TYPE_CHECKING:
    from station.run.probe import JointsRead

PASSWORD_ENV = "STATION_RWS_PASSWORD"


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "read-joints",
        help="read joint angles and flange position from the robot controller (RWS or EGM)",
        description="Read the robot's joint angles (deg) and flange position in the base "
        "frame (mm) over ABB Robot Web Services, or listen for EGM feedback.",
    )
    source = p.add_mutually_exclusive_group(required=True)
    source.add_argument("--rws", metavar="URL", help="controller, e.g. http://192.168.125.1")
    source.add_argument("--egm-port", type=int, metavar="PORT", help="listen for EGM on UDP PORT")
    p.add_argument("--rw", type=int, choices=[6, 7],
                   help="RobotWare version (default: 7 for https://, 6 for http://)")
    p.add_argument("--user", help='RWS user (default: RW6 "Default User", RW7 "Admin")')
    p.add_argument("--password", help=f"RWS password (default: ${PASSWORD_ENV}, else robotics)")
    p.add_argument("--insecure", action="store_true",
                   help="do not verify the controller's TLS certificate (self-signed, RW7)")
    p.add_argument("--ca-file", metavar="PEM", help="trust this CA/certificate file (RW7)")
    p.add_argument("--timeout", type=float, default=5.0, metavar="S",
                   help="timeout per request / for the first EGM message, s (default 5)")
    p.add_argument("--egm-host", default="0.0.0.0",
                   help="address to listen on for EGM (default 0.0.0.0, all interfaces)")
    p.add_argument("--egm-window", type=float, default=1.0, metavar="S",
                   help="how long to listen for the EGM rate, s (default 1)")
    p.add_argument("--json", action="store_true",
                   help='print {"joints_deg": [...], "cartesian_mm": [...]}')
    p.add_argument("--verbose", "-v", action="store_true", help="log requests to stderr")
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    if args.verbose:
        logging.basicConfig(level=logging.INFO, stream=sys.stderr,
                            format="%(levelname)s %(name)s: %(message)s")
    if not args.timeout > 0:
        raise StationError(f"--timeout {args.timeout}: must be > 0")
    result = (_read_egm(args) if args.egm_port is not None else _read_rws(args)).to_json()
    if args.json:
        print(json.dumps(result))
    else:
        print(_line(result))
    return 0


def _read_rws(args: argparse.Namespace) -> JointsRead:
    if args.insecure and args.ca_file:
        raise StationError("--insecure and --ca-file contradict each other; give one")
    verify: bool | str = args.ca_file or not args.insecure
    password = args.password if args.password is not None else os.environ.get(PASSWORD_ENV)
    return steps.read_rws(args.rws, rw=args.rw, user=args.user, password=password,
                          verify_tls=verify, timeout_s=args.timeout)


def _read_egm(args: argparse.Namespace) -> JointsRead:
    if not 0 <= args.egm_port <= 65535:
        raise StationError(f"--egm-port {args.egm_port}: must be 0..65535")
    return steps.read_egm(args.egm_port, host=args.egm_host, timeout_s=args.timeout,
                          window_s=args.egm_window)


def _line(result: dict[str, object]) -> str:
    def fmt(values: object) -> str:
        if not isinstance(values, Sequence):
            return "n/a"
        return " ".join(f"{float(v):.3f}" for v in values)

    text = f"joints_deg: {fmt(result['joints_deg'])}  cartesian_mm: {fmt(result['cartesian_mm'])}"
    if "rate_hz" in result:
        text += f"  rate_hz: {float(result['rate_hz']):.1f}"  # type: ignore[arg-type]
    return text
