"""`station sim serve`: run the virtual cell's fakes in the foreground until Ctrl-C.

    station sim serve [--seed S] [--faults SPEC] [--config CELL.toml] [--egm-port 6510]
                      [--rws-port 0] [--time-scale X] [--poses N]

Prints the indicator's device path, the RWS URL and the EGM port the cell streams to,
then serves until Ctrl-C or SIGTERM (exit 0). Point `station read-indicator`,
`station read-joints` or `station collect --config` at them.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading
from pathlib import Path
from types import FrameType

from station import config
from station import run as steps
from station.errors import StationError


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser("sim", help="the virtual cell", description="The virtual cell.")
    sub = p.add_subparsers(dest="sim_command", metavar="COMMAND", required=True)
    s = sub.add_parser("serve", help="run the virtual cell's fakes until Ctrl-C",
                       description="Serve the virtual cell: Modbus RTU indicator on a pty, RWS "
                       "controller on loopback HTTP, EGM feedback over UDP.")
    s.add_argument("--seed", type=int, help="virtual cell seed (default: [sim] seed)")
    s.add_argument("--faults", metavar="SPEC",
                   help="e.g. crc=0.1,drop=0.05,rws503=1,egm_loss=0.01")
    s.add_argument("--config", type=Path, metavar="CELL.toml",
                   help="cell configuration (default: fixtures/cells/sim.toml)")
    s.add_argument("--egm-port", type=int, default=6510,
                   help="UDP port on 127.0.0.1 to stream EGM feedback to (default 6510, 0: none)")
    s.add_argument("--rws-port", type=int, default=0, help="TCP port for RWS (default: any free)")
    s.add_argument("--time-scale", type=float, metavar="X",
                   help="motion time scale (default: [sim] time_scale)")
    s.add_argument("--poses", type=int, default=120, metavar="N",
                   help="poses the collection will take: the layout of the gross= and creep= "
                        "faults (default 120)")
    s.set_defaults(run=run_serve)


def run_serve(args: argparse.Namespace) -> int:
    if not 0 <= args.egm_port <= 65535 or not 0 <= args.rws_port <= 65535:
        raise StationError("--egm-port and --rws-port must be 0..65535")
    if args.time_scale is not None and not args.time_scale > 0:
        raise StationError(f"--time-scale {args.time_scale}: must be > 0")
    if args.poses < 1:
        raise StationError(f"--poses {args.poses}: must be at least 1")
    cell_config = config.cell.load_config(args.config)
    settings = steps.sim_settings(cell_config, seed=args.seed, faults=args.faults,
                                  time_scale=args.time_scale, n_poses=args.poses)
    stop = threading.Event()

    def on_signal(signum: int, frame: FrameType | None) -> None:
        stop.set()

    previous = {sig: signal.signal(sig, on_signal) for sig in (signal.SIGINT, signal.SIGTERM)}
    cell = None
    try:
        cell = steps.serve_cell(cell_config, settings, egm_port=args.egm_port or None,
                                rws_port=args.rws_port)
        print(f"indicator: {cell.device_path} ({cell.register_map.name})")
        print(f"rws: {cell.rws_url} ({settings.rws_dialect})")
        if cell.ca_file:
            print(f"rws ca file: {cell.ca_file}")
        print(f"egm: udp 127.0.0.1:{args.egm_port}" if args.egm_port else "egm: off")
        print(f"seed: {settings.seed}  faults: {settings.faults}  "
              f"time scale: {settings.motion.time_scale:g}")
        print("serving; Ctrl-C to stop", flush=True)
        while not stop.wait(0.5):
            pass
    finally:
        if cell is not None:
            cell.stop()
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    print("stopped", file=sys.stderr)
    return 0
