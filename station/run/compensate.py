"""The compensate step: a calibration applied to robot targets, previewed target by target,
then written (compensated.csv, Compensated.mod, compensation.json; station.compensate).

`station compensate` and the TUI's compensation screen both run it: `preview_compensation`
loads and checks the calibration (its digest, the robot model and serial), reads the
targets and solves every one (nothing is written, so a screen can show the result first);
`write_compensation` writes the three files, all or none. The validation poses can be the
targets: `validation_targets` reads the program's joint targets a validation session
measured and `write_joint_targets` puts them in a TARGETS.csv, so the same file can be
given to `station compensate`.
"""

from __future__ import annotations

import csv
import io
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station.compensate.apply import NOT_COMPENSATED, Compensation
from station.compensate.targets import Targets
from station.errors import StationError

TOOLS = ("flange", "hook")  # the named TCPs; anything else is X,Y,Z[,QW,QX,QY,QZ] in tool0


@dataclass(frozen=True)
class CompensationRequest:
    """What `station compensate` is asked: the calibration, the targets, the TCP (None:
    the flange), the robot model and serial the program is for."""

    calibration: Path
    targets: Path
    tool: str | None = None
    robot: str | None = None
    robot_serial: str | None = None
    other_robot: bool = False


@dataclass(frozen=True)
class TargetPreview:
    """One target as the operator sees it before anything is written."""

    name: str
    status: str  # station.compensate.apply.STATUSES
    correction_mm: float  # the flange displacement the correction commands (NaN: none)
    max_correction_deg: float  # the largest joint correction (NaN: none)
    in_envelope: bool | None  # None: the calibration records no envelope
    reason: str  # the worst problem in words ("" when the target is ok)

    @property
    def compensated(self) -> bool:
        return self.status not in NOT_COMPENSATED


@dataclass(frozen=True)
class CompensationPreview:
    """The solved targets, not written yet."""

    request: CompensationRequest
    targets: Targets
    result: Compensation
    identity: dict[str, Any]  # station.compensate.calibration_file.load_calibration's record
    robot_check: dict[str, Any]

    def rows(self) -> list[TargetPreview]:
        c = self.result
        status = c.status
        worst: dict[int, str] = {}
        for row, kind, text in c.problems:  # problems are sorted worst first per row
            if kind == status[row]:
                worst.setdefault(row, text)
        correction = np.abs(c.correction_deg)
        largest = [float(np.max(r)) if np.all(np.isfinite(r)) else float("nan")
                   for r in correction]
        return [TargetPreview(
            name=name, status=status[row], correction_mm=float(c.correction_mm[row]),
            max_correction_deg=largest[row],
            in_envelope=None if c.in_envelope is None else bool(c.in_envelope[row]),
            reason=worst.get(row, ""))
            for row, name in enumerate(self.targets.names)]

    @property
    def n_compensated(self) -> int:
        return int(self.result.compensated.sum())

    @property
    def exit_code(self) -> int:
        """`station compensate`'s: 0 every target compensated, 1 some could not be, 2 a
        target is out of reach of the nominal robot (bad input)."""
        statuses = set(self.result.status)
        if "unreachable" in statuses:
            return 2
        return 1 if statuses & set(NOT_COMPENSATED) else 0

    def summary_line(self, out: Path | None = None) -> str:
        where = f"{out}: " if out is not None else ""
        return (f"{where}{self.n_compensated} of {self.targets.n_targets} targets compensated "
                f"(calibration {self.identity['digest'][:12]}, TCP {self.result.tool.source}); "
                "orientation comes from the kinematic model, a single cable does not "
                "measure it")


def preview_compensation(request: CompensationRequest) -> CompensationPreview:
    """Load and check the calibration, read the targets and solve each one; nothing is
    written. StationError for bad input (before anything is solved)."""
    from station.compensate.apply import compensate
    from station.compensate.calibration_file import load_calibration
    from station.compensate.frames import parse_tool
    from station.compensate.targets import read_targets
    from station.model.digest import check_same_robot
    from station.model.parameters import HOOK

    calibration, identity = load_calibration(request.calibration, robot=request.robot)
    robot_check = check_same_robot(identity["robot_serial"], request.robot_serial,
                                   other_robot=request.other_robot, target="robot")
    targets = read_targets(request.targets)
    robot = calibration.layout.robot
    tool = parse_tool(request.tool, calibration.values[HOOK], robot.tool0_rz_rad)
    return CompensationPreview(request, targets, compensate(calibration, targets, tool),
                               identity, robot_check)


def write_compensation(preview: CompensationPreview, out: Path) -> list[Path]:
    """compensated.csv, Compensated.mod and compensation.json into `out` (all or none;
    `out` must not exist, or be empty); the paths written."""
    from station.compensate.output import CSV_NAME, JSON_NAME, MODULE_FILE, write_outputs

    write_outputs(out, preview.result, {"calibration": preview.identity,
                                        "robot_check": preview.robot_check,
                                        "targets": str(preview.request.targets)})
    return [out / CSV_NAME, out / MODULE_FILE, out / JSON_NAME]


def free_output_dir(base: Path) -> Path:
    """`base`, or base-2, base-3 ... : the first that does not exist or is an empty
    directory (a compensation never replaces an earlier one)."""
    candidate, n = base, 2
    while candidate.exists() and (not candidate.is_dir() or any(candidate.iterdir())):
        candidate = base.with_name(f"{base.name}-{n}")
        n += 1
    return candidate


# -- the validation poses as targets ------------------------------------------------------------

def validation_targets(validation_session: Path) -> np.ndarray:
    """The program's joint targets (deg, (n, 6)) a validation session measured: the poses
    `station validate` chose inside the calibration's envelope."""
    from station.session import read_session
    from station.validate.evaluation import SOURCE_KIND

    session = read_session(validation_session)
    source = (session.config or {}).get("source") or {}
    if source.get("kind") != SOURCE_KIND or "intended_deg" not in source:
        raise StationError(f"{validation_session}: not a validation session (it records no "
                           "validation poses)")
    joints = np.asarray(source["intended_deg"], float)
    if joints.ndim != 2 or joints.shape[1] != 6 or joints.shape[0] == 0:
        raise StationError(f"{validation_session}: its validation poses are not n x 6 joints")
    return joints


def write_joint_targets(path: Path, joints_deg: np.ndarray, prefix: str = "val") -> Path:
    """A TARGETS.csv of joint targets named prefix_1 ... (the joints layout of
    station.compensate.targets), written whole or not at all."""
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["name", "q1", "q2", "q3", "q4", "q5", "q6"])
    for k, row in enumerate(np.asarray(joints_deg, float), start=1):
        writer.writerow([f"{prefix}_{k}", *(repr(float(v)) for v in row)])
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        tmp.write_text(buffer.getvalue(), encoding="utf-8")
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise StationError(f"{path}: cannot write ({exc.strerror or exc})") from None
    return path


# -- onto the controller ------------------------------------------------------------------------

LOAD_MODES = ("MANR", "MANF")  # the controller's manual modes: a person holds the pendant
CONTROLLER_DIR = "$HOME"


def program_load_refusal(rws: Any) -> str:
    """Why Compensated.mod may not be loaded onto the controller now ("" when it may): the
    station changes a robot's program only in manual mode, with RAPID stopped."""
    mode = rws.operation_mode()
    if mode not in LOAD_MODES:
        return (f"the controller is in {mode}: switch it to manual (MANR) on the FlexPendant "
                "to load the module")
    if rws.rapid_running():
        return "RAPID is running: stop the program to load the module"
    return ""


def load_program_module(rws: Any, module: Path, task: str = "T_ROB1") -> str:
    """Upload `module` to the controller's $HOME and load it into `task` (replacing a
    module of the same name); where it went. StationError when the controller refuses."""
    from drivers.errors import DeviceError

    refusal = program_load_refusal(rws)
    if refusal:
        raise StationError(refusal)
    remote = f"{CONTROLLER_DIR}/{module.name}"
    try:
        rws.upload_file(remote, Path(module).read_bytes())
        rws.load_module(remote, task, replace=True)
    except OSError as exc:
        raise StationError(f"{module}: cannot read ({exc.strerror or exc})") from None
    except DeviceError as exc:
        raise StationError(f"the controller refused {module.name}: {exc}") from None
    return f"{task} ({remote})"
