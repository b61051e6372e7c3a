"""`station check (--sim [--seed S] [--drift MM] | --config CELL.toml) [--cal CAL.json]
--n 10 --out CHECK.json [--plot TREND.png]`: the quick drift check (station.check.compare).

Exit 0 for ok and watch, 1 for recalibrate, 2 for bad input or a device error. The check is
recorded in the registry, so `station history --robot SERIAL` shows the trend.
"""

from __future__ import annotations

import argparse
from dataclasses import replace
from pathlib import Path

from station import check, config, inputs
from station import run as steps
from station.commands.collect import add_sim_options, sim_request
from station.commands.history import add_registry_option, open_registry
from station.errors import StationError
from station.inputs.files import check_output_file
from station.inputs.outputs import add_force_option, refuse_existing
from station.model.digest import add_other_robot_flag


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "check",
        help="quick drift check: measure reference poses against the current calibration",
        description="Measure a few reference poses (chosen once per calibration, spread over "
        "its envelope) and compare the cable lengths with the calibration's prediction: ok, "
        "watch or recalibrate. Exit 0 ok/watch, 1 recalibrate, 2 bad input.",
    )
    where = parser.add_mutually_exclusive_group(required=True)
    where.add_argument("--sim", action="store_true", help="on the virtual cell")
    where.add_argument("--config", type=Path, metavar="CELL.toml", help="on this cell")
    add_sim_options(parser)
    parser.add_argument("--drift", type=float, metavar="MM",
                        help="virtual cell: its link lengths drift by MM (faults drift=MM)")
    parser.add_argument("--cal", type=Path, metavar="CAL.json",
                        help="the calibration to check (default: the registry's current "
                        "calibration of the cell's robot serial)")
    parser.add_argument("--n", type=int, default=None, metavar="N",
                        help="reference poses (default: [check] n_poses, 10)")
    parser.add_argument("--out", type=Path, required=True, metavar="CHECK.json",
                        help="the check's JSON (its session is written next to it, .h5)")
    parser.add_argument("--plot", type=Path, metavar="PNG",
                        help="write the robot's check trend from the registry as a PNG (a "
                        "derived file: an existing one is replaced with --force only)")
    add_registry_option(parser)
    add_other_robot_flag(parser)
    add_force_option(parser, "CHECK.json and its session", record=True)
    parser.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    inputs.kinds.require_kinds(("check --cal", args.cal))
    inputs.bounds.CHECK_POSES.check("--n", args.n)
    if args.drift is not None and not args.sim:
        raise StationError("--drift needs --sim")
    # before the cell starts
    steps.check.check_outputs(args.out, args.out.with_suffix(".h5"), args.force)
    if args.plot is not None:
        check_output_file(args.plot, "trend plot")
        refuse_existing([args.plot], "trend plot", force=args.force, record=False)
    sim = sim_request(args)  # refuses --seed, --faults and --time-scale without --sim
    cell = config.cell.load_config(args.config)  # None: the virtual cell's sim.toml
    if sim is not None:
        faults = sim.faults if sim.faults is not None else cell.sim.faults
        if args.drift is not None:
            faults = ",".join(p for p in (faults, f"drift={args.drift:g}") if p)
        sim = replace(sim, faults=faults)
    n = cell.check.n_poses if args.n is None else args.n
    doc = steps.run_check(steps.CheckRequest(cell=cell, calibration_path=args.cal, sim=sim,
                                             n_poses=n, registry=args.registry,
                                             other_robot=args.other_robot, force=args.force),
                          args.out)
    t = doc["thresholds_mm"]
    print(f"check of robot {doc['robot_serial'] or '(no serial)'}, calibration "
          f"{doc['calibration_digest'][:12]}: {doc['verdict'].upper()}")
    print(f"  {doc['n_poses']} of {doc['n_planned']} reference poses: RMS length error "
          f"{doc['rmse_mm']:.4f} mm, max {doc['max_mm']:.4f} mm (watch above {t['watch']:.4f} "
          f"mm, recalibrate above {t['recalibrate']:.4f} mm: {t['source']})")
    print(f"wrote {args.out} and {doc['session_path']}")
    print(f"recorded in the history: {doc['registry']}, entry {doc['registry_entry']}")
    if args.plot is not None:
        with open_registry(args.registry, args.config) as registry:
            checks = registry.entries(doc["robot_serial"], kind="check")
        check.plot.plot_trend(checks, args.plot)
        print(f"wrote {args.plot} ({len(checks)} checks)")
    return 1 if doc["verdict"] == "recalibrate" else 0
