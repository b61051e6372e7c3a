"""`station compensate CAL.json TARGETS.csv --out DIR [--tool X,Y,Z[,QW,QX,QY,QZ] | hook]`
(the step: `station.run.compensate`).

Writes DIR/compensated.csv, DIR/Compensated.mod and DIR/compensation.json (all or none;
see station.compensate.output). One line on stderr per target with a problem. Exit 0:
every target compensated (targets outside the envelope or near a singularity are
compensated, with a line); 1: some target could not be (outside the joint limits, the
calibrated IK did not converge, a correction beyond the robot file's
[plausible_correction]: implausible), the others are written, or the calibration fails
the certificate's parameters rule (refused outright, nothing written); 2: bad input (no
target layout, a quaternion of norm 0, a calibration of another robot, a target out of
reach: the reachable targets are still written). --force overrides both refusals (and
replaces the files in DIR); Compensated.mod then says so.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from station import compensate, inputs
from station import run as steps
from station.model.digest import add_other_robot_flag


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "compensate",
        help="apply a calibration to robot targets: corrected joints and a RAPID module",
        description="For each target, solve the calibrated inverse kinematics so that the "
        "real robot reaches the pose the nominal controller would have reached, and write "
        "compensated.csv, Compensated.mod (jointtargets and robtargets) and "
        "compensation.json into DIR. Orientation comes from the kinematic model: a single "
        "cable does not measure it.",
    )
    p.add_argument("calibration", type=Path, metavar="CAL.json")
    p.add_argument("targets", type=Path, metavar="TARGETS.csv",
                   help="[name,]q1..q6 (deg) or [name,]x,y,z,qw,qx,qy,qz,cf1,cf4,cf6,cfx")
    p.add_argument("--out", type=Path, required=True, metavar="DIR",
                   help="output directory (must not exist, or be empty)")
    p.add_argument("--tool", metavar="X,Y,Z[,QW,QX,QY,QZ]|hook",
                   help="TCP in tool0 as in RAPID tooldata (mm, quaternion), or 'hook' for "
                        "the calibration's identified hook (default: the flange, tool0)")
    p.add_argument("--robot", metavar="KEY",
                   help="the robot model the targets are for (e.g. irb120; default: the "
                        "calibration's); another model's calibration is refused")
    p.add_argument("--robot-serial", metavar="SERIAL",
                   help="serial of the robot the program runs on, checked against the "
                        "calibration's")
    add_other_robot_flag(p)
    p.add_argument("--force", action="store_true",
                   help="replace existing compensated.csv, Compensated.mod and "
                        "compensation.json in DIR (without --force: exit 2), and override "
                        "the refusals of an implausible calibration or target (exit 1 "
                        "without --force): they are written, and the module says so")
    p.set_defaults(run=run_compensate)


def run_compensate(args: argparse.Namespace) -> int:
    inputs.kinds.require_kinds(("compensate CALIBRATION", args.calibration))
    try:
        outcome = steps.compensate_targets(args.calibration, args.targets, args.tool, args.out,
                                           robot=args.robot, robot_serial=args.robot_serial,
                                           other_robot=args.other_robot, force=args.force)
    except compensate.plausibility.ImplausibleCalibration as exc:
        print(f"station: {exc}", file=sys.stderr)
        return exc.exit_code
    if outcome.warning:
        print(outcome.warning, file=sys.stderr)
    for name, row, status, message in steps.problem_lines(outcome):
        print(f"station: {name} (row {row + 2}): {status}: {message}", file=sys.stderr)
    print(outcome.summary_line(args.out))
    if outcome.compensation.in_envelope is None:
        print("note: the calibration records no envelope (an older file): the targets were not "
              "checked against the poses it was identified on")
    return outcome.exit_code
