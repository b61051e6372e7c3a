"""Writing a compensation: compensated.csv, Compensated.mod and compensation.json, all or none.

The three files are written into a temporary directory beside DIR and renamed to DIR in
one step, so DIR either holds a complete result or does not exist (an existing empty DIR
is replaced; a non-empty one is refused before anything is computed).

compensated.csv columns: `name`, the input columns, `q1_c`..`q6_c` (corrected joints,
deg), `dq1_deg`..`dq6_deg` (correction), `correction_mm` (flange displacement the
correction commands, nominal model), `residual_mm`, `residual_deg` (what the calibrated
IK left), `in_envelope` (true/false, empty when the calibration records no envelope),
`within_limits`, `converged`, `status`, the robtarget written to the module (`x_c`,
`y_c`, `z_c`, `qw_c`..`qz_c`, `cf1_c`..`cfx_c`) and, for pose targets, the nominal joints
the closed-form IK found (`q1_n`..`q6_n`). Values not computed are empty.
"""

from __future__ import annotations

import csv
import datetime as dt
import io
import json
import os
import shutil
import tempfile
from pathlib import Path
from typing import Any

import numpy as np

from station.compensate.apply import Compensation
from station.compensate.rapid import module_text
from station.errors import StationError
from station.inputs.files import check_output_dir as check_writable_dir

CSV_NAME = "compensated.csv"
MODULE_FILE = "Compensated.mod"
JSON_NAME = "compensation.json"
ROBTARGET_COLUMNS = ("x_c", "y_c", "z_c", "qw_c", "qx_c", "qy_c", "qz_c",
                     "cf1_c", "cf4_c", "cf6_c", "cfx_c")


def check_output_dir(out: Path, force: bool = False) -> None:
    """StationError if `out` exists and is not an empty directory (with `force`: if it is
    not a directory; its compensation files are then replaced), or cannot be written."""
    if out.exists() and not out.is_dir():
        raise StationError(f"{out}: is a file, expected a folder for the compensation files")
    if out.exists() and any(out.iterdir()) and not force:
        raise StationError(f"{out}: already exists and is not empty (the compensation files "
                           "are derived); choose another --out, or pass --force to replace "
                           "them")
    check_writable_dir(out, "compensation files")


def _number(value: float) -> str:
    return "" if not np.isfinite(value) else repr(float(value))


def _flag(value: bool | None) -> str:
    return "" if value is None else ("true" if value else "false")


def csv_text(c: Compensation) -> str:
    targets = c.targets
    header = ["name", *targets.columns]
    header += [f"q{j}_c" for j in range(1, 7)] + [f"dq{j}_deg" for j in range(1, 7)]
    header += ["correction_mm", "residual_mm", "residual_deg", "in_envelope", "within_limits",
               "converged", "status", *ROBTARGET_COLUMNS]
    pose = targets.layout == "pose"
    if pose:
        header += [f"q{j}_n" for j in range(1, 7)]
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(header)
    status = c.status
    for row, name in enumerate(targets.names):
        computed = np.isfinite(c.corrected_deg[row]).all()
        robtarget = ["" for _ in ROBTARGET_COLUMNS]
        if computed:
            robtarget = [_number(v) for v in c.robtarget_mm[row]]
            robtarget += [_number(v) for v in c.robtarget_quaternion[row]]
            robtarget += [str(int(v)) for v in c.robtarget_conf[row]]
        fields = [name, *targets.text[row]]
        fields += [_number(v) for v in c.corrected_deg[row]]
        fields += [_number(v) for v in c.correction_deg[row]]
        fields += [_number(c.correction_mm[row]), _number(c.residual_mm[row]),
                   _number(c.residual_deg[row]),
                   _flag(None if c.in_envelope is None else bool(c.in_envelope[row])),
                   _flag(bool(c.within_limits[row])), _flag(bool(c.converged[row])),
                   status[row], *robtarget]
        if pose:
            fields += [_number(v) for v in c.nominal_deg[row]]
        writer.writerow(fields)
    return buffer.getvalue()


def summary(c: Compensation, identity: dict[str, Any], written_at: dt.datetime) -> dict[str, Any]:
    """compensation.json: what was compensated with which calibration, tool and result."""
    status = c.status
    counts = {s: status.count(s) for s in sorted(set(status))}
    ok = c.compensated
    finite = np.isfinite(c.residual_mm) & ok
    return {
        "format": "station-compensation",
        "version": 1,
        "written_at": written_at.isoformat(),
        **identity,
        "tool": {"position_mm": [float(v) for v in c.tool.position_mm],
                 "quaternion": [float(v) for v in c.tool.quaternion],
                 "frame": "tool0", "source": c.tool.source},
        "layout": c.targets.layout,
        "n_targets": c.targets.n_targets,
        "n_compensated": int(ok.sum()),
        "status_counts": counts,
        "max_residual_mm": float(np.max(c.residual_mm[finite])) if finite.any() else None,
        "max_residual_deg": float(np.max(c.residual_deg[finite])) if finite.any() else None,
        "max_correction_mm": float(np.nanmax(c.correction_mm[ok])) if ok.any() else None,
        "plausible_correction": None if c.limit is None else {
            "flange_mm": c.limit.flange_mm, "joint_deg": c.limit.joint_deg,
            "source": c.limit.source},
        "forced": c.force,
        "calibration_refused": c.calibration_refusal or None,
        "problems": [{"name": c.targets.names[row], "status": kind, "message": text}
                     for row, kind, text in c.problems],
        "orientation_note": "orientation comes from the kinematic model; a single cable does "
                            "not measure it",
        "terms_note": c.terms_note or None,
    }


def write_outputs(
    out: Path, c: Compensation, identity: dict[str, Any], written_at: dt.datetime | None = None,
    force: bool = False,
) -> None:
    """compensated.csv, Compensated.mod and compensation.json into `out`, atomically (with
    `force` into a folder that holds files: each of the three replaced in turn)."""
    check_output_dir(out, force)
    written_at = written_at or dt.datetime.now(dt.UTC)
    module = module_text(
        c,
        calibration_digest=identity["calibration"]["digest"],
        robot_serial=identity["calibration"].get("robot_serial"),
        robot_model=identity["calibration"].get("robot_model", ""),
        calibration_name=Path(identity["calibration"]["path"]).name,
        written_at=written_at,
    )
    files = {
        CSV_NAME: csv_text(c),
        MODULE_FILE: module,
        JSON_NAME: json.dumps(summary(c, identity, written_at), indent=2) + "\n",
    }
    if out.is_dir() and any(out.iterdir()):
        _replace_files(out, files)
        return
    parent = out.resolve().parent
    try:
        staging = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    except OSError as exc:
        raise StationError(f"{parent}: cannot write there ({exc})") from None
    try:
        for name, text in files.items():
            (staging / name).write_text(text, encoding="utf-8")
        os.chmod(staging, 0o755)
        if out.exists():
            out.rmdir()  # empty (checked above)
        os.rename(staging, out)
    except OSError as exc:
        shutil.rmtree(staging, ignore_errors=True)
        raise StationError(f"{out}: cannot write the results ({exc})") from None


def _replace_files(out: Path, files: dict[str, str]) -> None:
    """Each file written beside its old self and renamed over it (--force)."""
    for name, text in files.items():
        tmp = out / f".{name}.{os.getpid()}.tmp"
        try:
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, out / name)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise StationError(f"{out / name}: cannot write ({exc.strerror or exc})") from None
