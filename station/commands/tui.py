"""`station tui [--sim [--seed S]] [--config CELL.toml]`: the operator's terminal interface."""

from __future__ import annotations

import argparse
from pathlib import Path

from station import config
from station.commands.collect import parse_faults
from station.errors import StationError
from station.tui.state import TuiOptions


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "tui",
        help="the operator's terminal interface: setup, collection, identification, certificate",
        description="Run the calibration station's operator interface.",
    )
    parser.add_argument("--config", type=Path, metavar="CELL.toml",
                        help="cell configuration (default with --sim: fixtures/cells/sim.toml)")
    parser.add_argument("--sim", action="store_true",
                        help="run against the virtual cell (fakes of every device, in a "
                             "process of their own)")
    parser.add_argument("--seed", type=int, default=None,
                        help="virtual cell and plan seed (default: the config's [sim] seed)")
    parser.add_argument("--time-scale", type=float, default=None, metavar="F",
                        help="virtual cell: durations times F (0.01 = 100x faster; default the "
                             "config's [sim] time_scale)")
    parser.add_argument("--sessions-dir", type=Path, default=Path("sessions"), metavar="DIR",
                        help="where new session files go (default ./sessions)")
    parser.add_argument("--faults", default=None, metavar="SPEC",
                        help="virtual cell: its faults, as `station sim serve --faults` "
                             "(e.g. drift=0.3; default the config's [sim] faults)")
    parser.add_argument("--sim-poses", type=int, default=None, metavar="N",
                        help="virtual cell: the poses its gross, creep and drift faults unfold "
                             "over (default the plan size; 10 makes drift=MM reach MM within "
                             "a 10-pose drift check, as `station check --sim --drift MM`)")
    parser.add_argument("--poses", type=int, default=None, metavar="N",
                        help="plan size to offer (default 120)")
    parser.add_argument("--operator", default="", help="operator's name to fill in")
    parser.add_argument("--attended", action="store_true",
                        help="start in attended mode: review every pose (F4 toggles)")
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from station.tui.app import StationApp  # textual, only for `station tui`

    if args.config is None and not args.sim:
        raise StationError("give --config CELL.toml for a real cell, or --sim for the virtual one")
    if args.time_scale is not None and not args.time_scale > 0:
        raise StationError(f"--time-scale {args.time_scale:g} must be > 0")
    if args.poses is not None and not 31 < args.poses <= 1000:
        raise StationError(f"--poses {args.poses}: choose 32..1000 (more than the 31 parameters)")
    if (args.faults is not None or args.sim_poses is not None) and not args.sim:
        raise StationError("--faults and --sim-poses need --sim")
    if args.sim_poses is not None and args.sim_poses < 1:
        raise StationError(f"--sim-poses {args.sim_poses}: choose 1 or more")
    if args.faults is not None:
        parse_faults(args.faults)  # a bad spec is refused here, not on the screen
    cell = config.cell.load_config(args.config)
    seed = cell.sim.seed if args.seed is None else args.seed
    options = TuiOptions(sim=args.sim, seed=seed, config_path=args.config,
                         sessions_dir=args.sessions_dir, time_scale=args.time_scale,
                         plan_poses=args.poses, attended=args.attended, faults=args.faults,
                         sim_poses=args.sim_poses)
    app = StationApp(cell, options)
    app.state.operator = args.operator
    app.run()
    if app.fatal_error is not None:
        raise app.fatal_error  # one line on stderr, exit 2 (station.cli)
    return 0
