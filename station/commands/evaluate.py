"""`station evaluate CAL.json DATA --out EVAL.json`: apply a calibration to new poses
(the step: `station.run.evaluate`).

Per pose: nominal and calibrated residual (predicted minus measured, mm) and whether the
pose lies inside the calibration's validity envelope (station.model.envelope: the joint region
it was identified on). A calibration is only known to hold inside it; when any pose is
outside, one warning line on stderr gives the figures inside and outside. Poses of another
cell (the calibration's anchor, fitted to them, moves far: station.identify.anchor) and a
calibration without a digest get one warning line each.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from station import inputs, model
from station import run as steps
from station.inputs.files import check_output_file
from station.inputs.outputs import add_force_option, refuse_existing
from station.model.digest import add_other_robot_flag


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "evaluate",
        help="apply a calibration to new poses without refitting",
        description="Predict cable lengths of new poses with a calibration (no refitting: the "
        "anchor and cable zero come from the calibration) and report nominal vs calibrated error.",
    )
    parser.add_argument("calibration", type=Path, help="calibration JSON from `station identify`")
    parser.add_argument("data", type=Path, help="RobotCali-layout CSV or station HDF5 session")
    parser.add_argument("--out", type=Path, required=True, help="evaluation JSON to write")
    add_other_robot_flag(parser)
    add_force_option(parser, "EVAL.json")
    parser.set_defaults(run=run)


def envelope_warning(result: dict) -> str | None:
    """The one stderr line when poses lie outside the envelope (None when none do)."""
    outside = result.get("outside_envelope")
    if not outside:
        return None
    parts = result["metrics_by_envelope"]

    def figures(where: str) -> str:
        m = parts[where]
        if m is None:
            return f"{where}: no poses"
        return (f"{where} {m['n_poses']}: calibrated RMSE {m['calibrated']['rmse_mm']:.4f} mm, "
                f"nominal {m['nominal']['rmse_mm']:.4f} mm")

    return (f"warning: {outside} of {result['n_poses']} poses lie outside the calibration's "
            f"envelope (the joint region it was identified on), where nothing bounds its error; "
            f"{figures('inside')}; {figures('outside')}")


def run(args: argparse.Namespace) -> int:
    inputs.kinds.require_kinds(("evaluate CALIBRATION", args.calibration),
                               ("evaluate DATA", args.data))
    check_output_file(args.out, "evaluation JSON")
    refuse_existing([args.out], "evaluation JSON", force=args.force, record=False)
    result = steps.evaluate_poses(args.calibration, args.data, other_robot=args.other_robot)
    args.out.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"{args.data}: {result['n_poses']} poses, calibration {args.calibration}")
    print(
        model.report.metrics_table(
            {"nominal": result["metrics"]["nominal"], "calibrated": result["metrics"]["calibrated"]}
        )
    )
    if result["outside_envelope"] is None:
        print("envelope: not recorded in this calibration (made before envelopes existed)")
    else:
        print(f"envelope: {result['n_poses'] - result['outside_envelope']} inside, "
              f"{result['outside_envelope']} outside")
    for warning in (*result["warnings"], envelope_warning(result)):
        if warning:
            print(warning, file=sys.stderr)
    print(f"wrote {args.out}")
    return 0
