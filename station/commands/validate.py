"""`station validate CAL.json (--sim [--seed S] | --config CELL.toml) --n 30 --out V.json
[--session V.h5]`: measure what the compensation gains, on fresh poses (station.run.validate).

Exit 0: the compensated distance error is below the uncompensated one (and below
--accept-rmse if given); 1: it is not; 2: bad input or a device error.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from station import config, inputs, validate
from station import run as steps
from station.commands.collect import ProgressPrinter, add_sim_options, sim_request
from station.errors import StationError
from station.inputs.outputs import add_force_option
from station.model.digest import add_other_robot_flag


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "validate",
        help="validation run: fresh poses, compensated and uncompensated, measured",
        description="Choose fresh poses inside the calibration's envelope, move the robot "
        "to their compensated joints and then to the uncompensated ones, measure the cable "
        "length at each (the collection's per-pose procedure, into a session of its own) and "
        "write the distance errors, the repeatability and (virtual cell) the true 3D error "
        "to V.json.",
    )
    p.add_argument("calibration", type=Path, metavar="CAL.json")
    p.add_argument("--sim", action="store_true",
                   help="on the virtual cell (its fakes in a process of their own)")
    p.add_argument("--config", type=Path, metavar="CELL.toml",
                   help="cell configuration (default with --sim: fixtures/cells/sim.toml)")
    add_sim_options(p)
    p.add_argument("--n", type=int, default=30, help="fresh poses (default 30)")
    p.add_argument("--out", type=Path, required=True, metavar="V.json")
    p.add_argument("--session", type=Path, metavar="V.h5",
                   help="the validation session (default: V.json with the suffix .h5)")
    p.add_argument("--pose-seed", type=int, metavar="S",
                   help="seed of the pose choice (default: the cell's seed)")
    p.add_argument("--accept-rmse", type=float, metavar="MM",
                   help="exit 1 when the compensated RMSE is above this (mm)")
    add_other_robot_flag(p)
    add_force_option(p, "V.json and its session", record=True)
    p.set_defaults(run=run_validate)


def run_validate(args: argparse.Namespace) -> int:
    inputs.kinds.require_kinds(("validate CALIBRATION", args.calibration))
    if not args.sim and args.config is None:
        raise StationError("validate needs --sim or --config CELL.toml")
    inputs.bounds.VALIDATION_POSES.check("--n", args.n)
    sim = sim_request(args)
    session = args.session or args.out.with_suffix(".h5")
    steps.validate.check_outputs(args.out, session, args.force)  # before the cell starts
    request = steps.ValidationRequest(calibration=args.calibration,
                                      cell=config.cell.load_config(args.config), sim=sim,
                                      n_poses=args.n, seed=args.pose_seed,
                                      other_robot=args.other_robot, force=args.force)
    doc = steps.run_validation(request, args.out, session, subscribers=[ProgressPrinter()])
    for line in validate.evaluation.format_report(doc):
        print(line)
    print(f"-> {args.out} (session {session}, SHA-256 {doc['session_sha256'][:12]})")
    compensated = doc["compensated"]["rmse_mm"]
    if compensated >= doc["uncompensated"]["rmse_mm"]:
        print("the compensation did not reduce the distance error")
        return 1
    if args.accept_rmse is not None and compensated > args.accept_rmse:
        print(f"compensated RMSE {compensated:.4f} mm is above --accept-rmse {args.accept_rmse}")
        return 1
    return 0
