"""The compensate step: a calibration applied to robot targets (`station compensate`, and
the TUI's compensation screen, which previews the targets before it writes them).

`compensate_targets` loads and checks the calibration (its robot model, and the serial
of the robot the program runs on), reads the targets, solves the calibrated inverse
kinematics for each (`station.compensate.apply`) and, given an output directory, writes
compensated.csv, Compensated.mod and compensation.json there (all or none:
`station.compensate.output`). Without one nothing is written: the per-target results are
the preview.

    outcome = compensate_targets(Path("CAL.json"), Path("TARGETS.csv"), "hook", None)
    for target in outcome.targets:   # name, status, corrected joints, correction
        ...
    outcome = compensate_targets(Path("CAL.json"), Path("TARGETS.csv"), "hook", Path("out"))
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from station.compensate.apply import NOT_COMPENSATED


@dataclass(frozen=True)
class TargetResult:
    """One target: its name and row (0-based, the CSV's line is row + 2), its worst status
    (`station.compensate.apply.STATUSES`: "ok", "near_singularity", "outside_envelope", or
    one of the NOT_COMPENSATED), the problems' lines, the nominal and the corrected joints
    (deg; NaN where not computed) and the correction at the flange (mm)."""

    row: int
    name: str
    status: str
    problems: tuple[str, ...]
    nominal_deg: tuple[float, ...]
    corrected_deg: tuple[float, ...]
    correction_mm: float

    @property
    def compensated(self) -> bool:
        """The target has corrected joints the controller can be given."""
        return self.status not in NOT_COMPENSATED


@dataclass(frozen=True)
class CompensationOutcome:
    """What the step did: the per-target results, the whole `Compensation`, the
    calibration's identity and the robot check, the TCP used, and where the files went
    (None: a preview, nothing written)."""

    targets: tuple[TargetResult, ...]
    compensation: Any  # station.compensate.apply.Compensation
    calibration: dict[str, Any]  # station.compensate.calibration_file.load_calibration's
    robot_check: dict[str, Any]
    tool: Any  # station.compensate.frames.Tool
    written_to: Path | None = None

    @property
    def n_compensated(self) -> int:
        return sum(t.compensated for t in self.targets)

    @property
    def exit_code(self) -> int:
        """2: some target is out of reach (bad input); 1: some other target could not be
        compensated; 0: every target was (`station compensate`'s exit code)."""
        statuses = {t.status for t in self.targets}
        if "unreachable" in statuses:
            return 2
        return 1 if statuses & set(NOT_COMPENSATED) else 0


def compensate_targets(calibration_path: Path, targets: Path | Any, tool: str | Any | None = None,
                       out_dir: Path | None = None, *, robot: str | None = None,
                       robot_serial: str | None = None,
                       other_robot: bool = False) -> CompensationOutcome:
    """Compensate `targets` (a TARGETS.csv path, or `station.compensate.targets.Targets`
    already read) with the calibration at `calibration_path` for the TCP `tool` (the
    --tool text "X,Y,Z[,QW,QX,QY,QZ]" or "hook", a `Tool`, or None: the flange, tool0);
    write the results into `out_dir` when given (it must not exist, or be empty: checked
    before any work). robot: the model the targets are for (another model's calibration
    is refused); robot_serial: the robot the program runs on, checked against the
    calibration's unless other_robot. StationError for bad input."""
    from station.compensate.apply import compensate
    from station.compensate.calibration_file import load_calibration
    from station.compensate.frames import Tool, parse_tool
    from station.compensate.output import check_output_dir, write_outputs
    from station.compensate.targets import read_targets
    from station.model.digest import check_same_robot
    from station.model.parameters import HOOK

    if out_dir is not None:
        check_output_dir(out_dir)
    calibration, identity = load_calibration(calibration_path, robot=robot)
    robot_check = check_same_robot(identity["robot_serial"], robot_serial,
                                   other_robot=other_robot, target="robot")
    if isinstance(targets, str | Path):
        targets = read_targets(targets)
    if not isinstance(tool, Tool):
        tool = parse_tool(tool, calibration.values[HOOK], calibration.layout.robot.tool0_rz_rad)
    result = compensate(calibration, targets, tool)
    if out_dir is not None:
        write_outputs(out_dir, result, {"calibration": identity, "robot_check": robot_check,
                                        "targets": targets.source})
    return CompensationOutcome(_per_target(result), result, identity, robot_check, tool, out_dir)


def _per_target(result: Any) -> tuple[TargetResult, ...]:
    problems: dict[int, list[str]] = {}
    for row, status, message in result.problems:
        problems.setdefault(row, []).append(f"{status}: {message}")
    statuses = result.status
    return tuple(
        TargetResult(row, name, statuses[row], tuple(problems.get(row, ())),
                     tuple(float(v) for v in result.nominal_deg[row]),
                     tuple(float(v) for v in result.corrected_deg[row]),
                     float(result.correction_mm[row]))
        for row, name in enumerate(result.targets.names))


def problem_lines(outcome: CompensationOutcome) -> list[tuple[str, int, str, str]]:
    """(target name, row, status, message) of every problem, in the order found."""
    names = outcome.compensation.targets.names
    return [(names[row], row, status, message)
            for row, status, message in outcome.compensation.problems]
