"""`station evaluate CAL.json DATA --out EVAL.json`: apply a calibration to new poses.

Per pose: nominal and calibrated residual (predicted minus measured, mm) and whether the
pose lies inside the calibration's validity envelope (station.model.envelope: the joint region
it was identified on). A calibration is only known to hold inside it; when any pose is
outside, one warning line on stderr gives the figures inside and outside.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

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
    parser.set_defaults(run=run)


def evaluate(calibration_path: Path, data_path: Path, *, other_robot: bool = False) -> dict:
    """{n_poses, metrics: {nominal, calibrated}, outside_envelope (a count, None if the
    calibration records no envelope), metrics_by_envelope {inside, outside}, poses [{index,
    nominal_mm, calibrated_mm, inside_envelope, envelope_distance}], robot_check} for a
    calibration on new poses.

    Refuses (StationError) a session of a robot whose serial differs from the calibration's
    unless `other_robot` (station.model.digest.check_same_robot)."""
    import numpy as np

    from station.datafiles.identity import robot_identity
    from station.datafiles.poses import load_poses
    from station.identify.metrics import length_metrics
    from station.model.calibration import read_calibration
    from station.model.digest import check_same_robot

    calibration = read_calibration(calibration_path)
    robot_check = check_same_robot(
        calibration.robot_serial, robot_identity(data_path).robot_serial,
        other_robot=other_robot, target=f"session {data_path}",
    )
    data = load_poses(data_path)
    nominal = calibration.predict_mm(data, calibrated=False) - data.length_mm
    calibrated = calibration.predict_mm(data) - data.length_mm
    envelope = calibration.envelope
    inside = None if envelope is None else envelope.contains(data.joints_deg)
    distance = None if envelope is None else envelope.distance(data.joints_deg)
    poses = [
        {
            "index": i,
            "nominal_mm": float(nominal[i]),
            "calibrated_mm": float(calibrated[i]),
            "inside_envelope": None if inside is None else bool(inside[i]),
            "envelope_distance": None if distance is None else float(distance[i]),
        }
        for i in range(data.n_poses)
    ]

    def split(mask: np.ndarray) -> dict | None:
        if not mask.any():
            return None
        return {"n_poses": int(mask.sum()), "nominal": length_metrics(nominal[mask]),
                "calibrated": length_metrics(calibrated[mask])}

    return {
        "n_poses": data.n_poses,
        "method": calibration.method,
        "model": calibration.model,
        "metrics": {"nominal": length_metrics(nominal), "calibrated": length_metrics(calibrated)},
        "outside_envelope": None if inside is None else int(np.sum(~inside)),
        "metrics_by_envelope": None
        if inside is None
        else {"inside": split(inside), "outside": split(~inside)},
        "envelope_radius": None if envelope is None else envelope.radius,
        "poses": poses,
        "calibration_digest": calibration.digest,
        "robot_check": robot_check,
    }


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
    from station.inputs.files import check_output_file
    from station.model.report import metrics_table

    check_output_file(args.out, "evaluation JSON")
    result = evaluate(args.calibration, args.data, other_robot=args.other_robot)
    args.out.write_text(json.dumps(result, indent=2) + "\n", encoding="utf-8")
    print(f"{args.data}: {result['n_poses']} poses, calibration {args.calibration}")
    print(
        metrics_table(
            {"nominal": result["metrics"]["nominal"], "calibrated": result["metrics"]["calibrated"]}
        )
    )
    if result["outside_envelope"] is None:
        print("envelope: not recorded in this calibration (made before envelopes existed)")
    else:
        print(f"envelope: {result['n_poses'] - result['outside_envelope']} inside, "
              f"{result['outside_envelope']} outside")
    warning = envelope_warning(result)
    if warning:
        print(warning, file=sys.stderr)
    print(f"wrote {args.out}")
    return 0
