"""The compensate step: a calibration applied to robot targets (`station compensate`, and
the TUI's compensation screen, which previews the targets before it writes them).

`compensate_targets` loads and checks the calibration (its digest, its robot model, and
the serial of the robot the program runs on), reads the targets, solves the calibrated
inverse kinematics for each (`station.compensate.apply`) and, given an output directory,
writes compensated.csv, Compensated.mod and compensation.json there (all or none:
`station.compensate.output`). Without one nothing is written: the per-target results are
the preview, and `write_compensation` writes that preview later (what the TUI does after
the operator has looked at it).

    outcome = compensate_targets(Path("CAL.json"), Path("TARGETS.csv"), "hook", None)
    for target in outcome.targets:   # name, status, correction, envelope, reason
        ...
    write_compensation(outcome, Path("out"))
    # or in one call, as `station compensate` does:
    outcome = compensate_targets(Path("CAL.json"), Path("TARGETS.csv"), "hook", Path("out"))

The validation poses can be the targets: `validation_targets` reads the program's joint
targets a validation session measured and `write_joint_targets` puts them in a
TARGETS.csv, so that the same file can be given to `station compensate`.
`load_program_module` puts Compensated.mod onto a controller in manual mode through RWS.
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from drivers.errors import DeviceError
from station import session as session_store  # lazy (PEP 562): h5py when a session is read
from station import validate  # lazy: only `validation_targets` asks it
from station.compensate.apply import IMPLAUSIBLE, Compensation, compensate, is_compensated
from station.compensate.calibration_file import load_calibration
from station.compensate.frames import Tool, parse_tool
from station.compensate.output import (
    CSV_NAME,
    JSON_NAME,
    MODULE_FILE,
    check_output_dir,
    write_outputs,
)
from station.compensate.plausibility import check_calibration
from station.compensate.targets import Targets, read_targets
from station.errors import StationError
from station.model.digest import check_same_robot
from station.model.parameters import HOOK

if TYPE_CHECKING:
    from drivers.abb.rws import RwsClient


@dataclass(frozen=True)
class TargetResult:
    """One target: its name and row (0-based, the CSV's line is row + 2), its worst status
    (`station.compensate.apply.STATUSES`: "ok", "near_singularity", "outside_envelope",
    "implausible", or one of the NOT_COMPENSATED), the problems' lines, the nominal and
    the corrected joints (deg; NaN where not computed), the correction at the flange (mm),
    the largest joint correction (deg, NaN: none), whether the target is inside the
    calibration's envelope (None: the calibration records none), the worst problem in
    words ("" when ok) and whether an implausible target is written anyway (--force)."""

    row: int
    name: str
    status: str
    problems: tuple[str, ...]
    nominal_deg: tuple[float, ...]
    corrected_deg: tuple[float, ...]
    correction_mm: float
    max_correction_deg: float = float("nan")
    in_envelope: bool | None = None
    reason: str = ""
    forced: bool = False

    @property
    def compensated(self) -> bool:
        """The target has corrected joints the controller is given."""
        return is_compensated(self.status, self.forced)


@dataclass(frozen=True)
class CompensationOutcome:
    """What the step did: the per-target results, the whole `Compensation`, the
    calibration's identity and the robot check, the TCP used, and where the files went
    (None: a preview, nothing written)."""

    targets: tuple[TargetResult, ...]
    compensation: Compensation
    calibration: dict[str, Any]  # station.compensate.calibration_file.load_calibration's
    robot_check: dict[str, Any]
    tool: Tool
    written_to: Path | None = None
    warning: str = ""  # the calibration's missing-digest warning ("" when its digest checked)

    @property
    def n_compensated(self) -> int:
        return sum(t.compensated for t in self.targets)

    @property
    def n_implausible(self) -> int:
        """Targets whose correction is beyond the robot file's [plausible_correction]."""
        return sum(t.status == IMPLAUSIBLE for t in self.targets)

    @property
    def exit_code(self) -> int:
        """2: some target is out of reach (bad input); 1: some other target could not be
        compensated (or was refused as implausible); 0: every target was (`station
        compensate`'s exit code)."""
        statuses = {t.status for t in self.targets}
        if "unreachable" in statuses:
            return 2
        return 0 if all(t.compensated for t in self.targets) else 1

    @property
    def targets_source(self) -> str:
        """Where the targets came from (the TARGETS.csv path as given)."""
        return str(self.compensation.targets.source)

    def summary_line(self, out: Path | None = None) -> str:
        """`station compensate`'s last line: how many targets were compensated, how many
        are implausible, the exit code, the calibration, the TCP."""
        where = f"{out}: " if out is not None else ""
        forced = self.compensation.force and self.n_implausible
        implausible = (f"{self.n_implausible} implausible"
                       + (" (written with --force)" if forced else ""))
        return (f"{where}{self.n_compensated} of {len(self.targets)} targets compensated, "
                f"{implausible}, exit {self.exit_code} (calibration "
                f"{self.calibration['digest'][:12]}, TCP {self.tool.source}); orientation "
                "comes from the kinematic model, a single cable does not measure it")


def compensate_targets(calibration_path: Path, targets: Path | Targets,
                       tool: str | Tool | None = None,
                       out_dir: Path | None = None, *, robot: str | None = None,
                       robot_serial: str | None = None, other_robot: bool = False,
                       force: bool = False) -> CompensationOutcome:
    """Compensate `targets` (a TARGETS.csv path, or `station.compensate.targets.Targets`
    already read) with the calibration at `calibration_path` for the TCP `tool` (the
    --tool text "X,Y,Z[,QW,QX,QY,QZ]" or "hook", a `Tool`, or None: the flange, tool0);
    write the results into `out_dir` when given (it must not exist, or be empty, unless
    `force` replaces the three files: checked before any work). robot: the model the
    targets are for (another model's calibration is refused); robot_serial: the robot the
    program runs on, checked against the calibration's unless other_robot. A TCP beyond
    the robot's reach is refused. StationError for bad input; ImplausibleCalibration
    (exit 1) for a calibration that fails the parameters rule, unless `force`, which then
    also writes implausible targets."""
    if out_dir is not None:
        check_output_dir(out_dir, force)
    calibration, identity = load_calibration(calibration_path, robot=robot)
    robot_check = check_same_robot(identity["robot_serial"], robot_serial,
                                   other_robot=other_robot, target="robot")
    if isinstance(targets, str | Path):
        targets = read_targets(targets)
    if not isinstance(tool, Tool):
        arm = calibration.layout.robot
        tool = parse_tool(tool, calibration.values[HOOK], arm.tool0_rz_rad, arm.reach_mm)
    refusal = check_calibration(calibration, Path(calibration_path).name, force)  # bad input first
    result = compensate(calibration, targets, tool, force=force, calibration_refusal=refusal)
    outcome = CompensationOutcome(_per_target(result), result, identity, robot_check, tool,
                                  None, calibration.digest_warning)
    if out_dir is None:
        return outcome
    write_compensation(outcome, out_dir, force=force)
    return CompensationOutcome(outcome.targets, result, identity, robot_check, tool, out_dir,
                               outcome.warning)


def write_compensation(outcome: CompensationOutcome, out: Path, force: bool = False) -> list[Path]:
    """compensated.csv, Compensated.mod and compensation.json of a computed `outcome` (a
    preview) into `out` (all or none; `out` must not exist, or be empty, unless `force`
    replaces the three files); the paths written."""
    write_outputs(out, outcome.compensation, {"calibration": outcome.calibration,
                                              "robot_check": outcome.robot_check,
                                              "targets": outcome.compensation.targets.source},
                  force=force)
    return [out / CSV_NAME, out / MODULE_FILE, out / JSON_NAME]


def _per_target(result: Compensation) -> tuple[TargetResult, ...]:
    problems: dict[int, list[str]] = {}
    worst: dict[int, str] = {}
    statuses = result.status
    for row, status, message in result.problems:  # sorted worst first per row
        problems.setdefault(row, []).append(f"{status}: {message}")
        if status == statuses[row]:
            worst.setdefault(row, message)
    correction = np.abs(result.correction_deg)
    envelope = result.in_envelope
    return tuple(
        TargetResult(row, name, statuses[row], tuple(problems.get(row, ())),
                     tuple(float(v) for v in result.nominal_deg[row]),
                     tuple(float(v) for v in result.corrected_deg[row]),
                     float(result.correction_mm[row]),
                     float(np.max(correction[row])) if np.all(np.isfinite(correction[row]))
                     else float("nan"),
                     None if envelope is None else bool(envelope[row]),
                     worst.get(row, ""), result.force)
        for row, name in enumerate(result.targets.names))


def problem_lines(outcome: CompensationOutcome) -> list[tuple[str, int, str, str]]:
    """(target name, row, status, message) of every problem, in the order found."""
    names = outcome.compensation.targets.names
    return [(names[row], row, status, message)
            for row, status, message in outcome.compensation.problems]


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
    session = session_store.read_session(validation_session)
    source = (session.config or {}).get("source") or {}
    if source.get("kind") != validate.evaluation.SOURCE_KIND or "intended_deg" not in source:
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


def program_load_refusal(rws: RwsClient) -> str:
    """Why Compensated.mod may not be loaded onto the controller now ("" when it may): the
    station changes a robot's program only in manual mode, with RAPID stopped."""
    mode = rws.operation_mode()
    if mode not in LOAD_MODES:
        return (f"the controller is in {mode}: switch it to manual (MANR) on the FlexPendant "
                "to load the module")
    if rws.rapid_running():
        return "RAPID is running: stop the program to load the module"
    return ""


def load_program_module(rws: RwsClient, module: Path, task: str = "T_ROB1",
                        notify: Callable[[str], None] | None = None) -> str:
    """Upload `module` to the controller's $HOME and load it into `task` (replacing a
    module of the same name); where it went. In manual mode the controller gives a remote
    client write access only once the FlexPendant grants RMMP: `notify` tells the operator
    to accept it there while the request is polled. StationError when the controller
    refuses, in one line naming what it wants."""
    refusal = program_load_refusal(rws)
    if refusal:
        raise StationError(refusal)
    remote = f"{CONTROLLER_DIR}/{module.name}"
    try:
        data = Path(module).read_bytes()
    except OSError as exc:
        raise StationError(f"{module}: cannot read ({exc.strerror or exc})") from None
    if notify is not None:
        notify(f"accept the request for write access (RMMP) on the FlexPendant to load "
               f"{module.name}")
    try:
        rws.request_rmmp()
    except DeviceError as exc:
        raise StationError(f"{exc}; accept the request on the FlexPendant when it asks"
                           ) from None
    try:
        rws.upload_file(remote, data)
        rws.load_module(remote, task, replace=True)
    except DeviceError as exc:
        raise StationError(f"the controller refused {module.name}: {exc}") from None
    finally:
        rws.cancel_rmmp()
    return f"{task} ({remote})"
