"""`station urdf [CAL.json] --robot KEY --out ROBOT.urdf [--force]`: the robot as a URDF.

Without CAL.json, the nominal URDF of the robot file KEY (a key of station/robots/ or a
path to a robot file); with it, the URDF of the geometry that calibration identified
(joint origins carry the identified DH deviations), naming its digest. Frames as the
ROS-Industrial support packages name them (base_link, joint_1..6, link_1..6, flange,
tool0; `station.export.urdf`). One line on stdout, with what the URDF cannot carry
(compliance, lost motion and other term families, the cell's anchor, hook and cable zero).
Exit 2: no --robot and no calibration, a calibration of another robot, an existing
ROBOT.urdf without --force, a bad robot file.
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path

from station import compensate, export, inputs, robots
from station.errors import StationError
from station.inputs.outputs import add_force_option, refuse_existing


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "urdf",
        help="the robot's nominal or calibrated kinematics as a URDF (ROS-Industrial frames)",
        description="Write the nominal URDF of a robot file, or given CAL.json the calibrated "
        "one: joint origins carry the identified geometry, frames as ROS-Industrial names "
        "them (base_link, joint_1..joint_6, link_1..link_6, flange, tool0). What a URDF "
        "cannot carry is named in an XML comment and in the output line.",
    )
    p.add_argument("calibration", type=Path, nargs="?", metavar="CAL.json",
                   help="a calibration (station identify); omitted: the nominal URDF")
    p.add_argument("--robot", metavar="KEY",
                   help="robot file key or path (default: the calibration's); a calibration "
                        "of another robot is refused")
    p.add_argument("--out", type=Path, required=True, metavar="ROBOT.urdf")
    add_force_option(p, "ROBOT.urdf")
    p.set_defaults(run=run_urdf)


def run_urdf(args: argparse.Namespace) -> int:
    inputs.kinds.require_kinds(("urdf CALIBRATION", args.calibration))
    refuse_existing([args.out], "URDF", force=args.force, record=False)
    if args.calibration is None and args.robot is None:
        raise StationError("urdf: name the robot (--robot KEY) or give a calibration")
    robot = None if args.robot is None else robots.load_robot(args.robot)
    calibration = None
    if args.calibration is not None:
        calibration, _ = compensate.calibration_file.load_calibration(
            args.calibration, None if robot is None else robot.key)
        robot = calibration.layout.robot
    assert robot is not None
    doc = export.urdf.build_urdf(robot, calibration)
    _write(args.out, doc.text)
    what = ("nominal" if calibration is None
            else f"calibrated (calibration {doc.digest})")
    left = "" if not doc.not_carried else "; not carried: " + "; ".join(doc.not_carried)
    print(f"wrote {args.out}: {robot.model}, {what}{left}")
    return 0


def _write(path: Path, text: str) -> None:
    """Write through a temporary file beside it: a reader never sees half a URDF."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(text, encoding="utf-8")
    os.replace(tmp, path)
