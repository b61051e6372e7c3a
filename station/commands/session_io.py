"""`station import`, `station export`, `station info`: sessions to and from CSV, and a look
inside one. The work is in station.session; this module only parses arguments."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from station import inputs, model, session
from station.inputs.files import check_output_file
from station.inputs.outputs import add_force_option, archive, archived_line, refuse_existing


def register(subparsers: argparse._SubParsersAction) -> None:
    imp = subparsers.add_parser(
        "import",
        help="import a RobotCali-layout CSV as a complete session file",
        description="Import poses from a RobotCali-layout CSV (x,y,z optional, q1..q6, L) "
        "into a new HDF5 session, marked complete. Identity comes from the options.",
    )
    imp.add_argument("csv", type=Path, metavar="CSV")
    imp.add_argument(
        "--out", type=Path, required=True, metavar="S.h5", help="session file to write"
    )
    imp.add_argument("--robot-model", default="IRB 120")
    imp.add_argument("--robot-serial", default="")
    imp.add_argument("--controller", default="", help="robot controller, e.g. IRC5 Compact")
    imp.add_argument("--robotware", default="", help="RobotWare version")
    imp.add_argument("--sensor-model", default="")
    imp.add_argument("--sensor-serial", default="")
    imp.add_argument("--indicator-model", default="")
    imp.add_argument("--indicator-serial", default="")
    imp.add_argument("--operator", default="")
    add_force_option(imp, "session file", record=True)
    imp.set_defaults(run=_run_import)

    exp = subparsers.add_parser(
        "export",
        help="export a session's poses as a RobotCali-layout CSV",
        description="Write the committed poses of a session as a RobotCali-layout CSV "
        "(x,y,z only if every pose has a controller position).",
    )
    exp.add_argument("session", type=Path, metavar="S.h5")
    exp.add_argument("--out", type=Path, required=True, metavar="CSV")
    add_force_option(exp, "CSV")
    exp.set_defaults(run=_run_export)

    info = subparsers.add_parser(
        "info",
        help="show a session's identity, pose count, completeness and ranges",
        description="Validate a session file and print its identity, pose count, whether "
        "it is complete, time span, cable-length range and joint ranges (mm, deg, s).",
    )
    info.add_argument("session", type=Path, metavar="S.h5")
    info.add_argument("--json", action="store_true", help="print JSON instead of text")
    info.set_defaults(run=_run_info)


def _run_import(args: argparse.Namespace) -> int:
    inputs.kinds.require_kinds(("import CSV", args.csv))
    check_output_file(args.out, "session")
    refuse_existing([args.out], "session", force=args.force, record=True)
    model.data.read_csv(args.csv)  # a bad CSV is refused before an old session is archived
    moved = archive([args.out]) if args.force else []
    identity = {
        "robot": {
            "model": args.robot_model,
            "serial": args.robot_serial,
            "controller": args.controller,
            "robotware": args.robotware,
        },
        "sensor": {"model": args.sensor_model, "serial": args.sensor_serial},
        "indicator": {"model": args.indicator_model, "serial": args.indicator_serial},
        "operator": args.operator,
    }
    n = session.convert.import_csv(args.csv, args.out, identity)
    if moved:
        print(archived_line(moved, f"session {args.out.name}"))
    print(f"{args.out}: {n} poses imported from {args.csv}")
    return 0


def _run_export(args: argparse.Namespace) -> int:
    inputs.kinds.require_kinds(("export SESSION", args.session))
    check_output_file(args.out, "CSV")
    refuse_existing([args.out], "CSV", force=args.force, record=False)
    complete, stored, planned = session.convert.is_complete(args.session)
    n = session.convert.export_csv(args.session, args.out, overwrite=args.force)
    if not complete:
        print(
            f"station: note: {args.session} is incomplete ({stored} of {planned} planned poses)",
            file=sys.stderr,
        )
    print(f"{args.out}: {n} poses exported from {args.session}")
    return 0


def _run_info(args: argparse.Namespace) -> int:
    kinds = inputs.kinds
    if kinds.USES["info SESSION"].require(args.session) is kinds.Kind.FLIGHT:
        flight_info = session.flight_info
        flight = flight_info.summarize_flight(args.session)
        print(json.dumps(flight, indent=2) if args.json else flight_info.render_flight(flight))
        return 0
    summary = session.summary.summarize(session.read_session(args.session))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        print(session.summary.render(summary))
    return 0
