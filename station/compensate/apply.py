r"""Compensate targets: the joints that make the calibrated robot do what the program meant.

For each intended target (a joint target q, or a TCP pose with confdata, solved for q by
the nominal closed-form IK), the intended TCP pose is the nominal one,

    T* = FK_nominal(q) * tool,

and the corrected joints q' solve FK_calibrated(q') * tool = T* in position and
orientation (`calibrated_ik`, Newton from q): the link angles, less the offsets of the
joint term families (compliance, backlash: `terms`) when the calibration has them. The
controller, which only knows the
nominal model, is then given q' (a jointtarget for MoveAbsJ) or its nominal pose
FK_nominal(q') * tool with the confdata of q' (a robtarget: the controller's own inverse
kinematics turns it back into q'). This is how commercial tools filter programs (RoboDK's
"filter program", DESIGN.md).

Orientation comes from the model: the cable measures the hook's distance from the anchor
only, so the link orientations follow from the identified kinematics, not from a
measurement of the tool's orientation.

Per target the result says whether it was reached (the nominal IK found a solution with
its confdata), whether the calibrated IK converged, whether q' is within the joint limits,
whether the target is inside the calibration's envelope (its nominal joints q, the space
the envelope's measured poses are in), what it cost (correction in deg per joint and mm at
the flange, as the nominal controller sees it) and whether that is a correction a robot of
its kind can need (the robot file's `[plausible_correction]`, `plausibility`): a larger
one is "implausible", not written unless forced.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from station.compensate import ik
from station.compensate.calibrated_ik import solve_pose
from station.compensate.frames import Tool, matrix_to_quaternion, quaternion_to_matrix
from station.compensate.plausibility import target_problems
from station.compensate.pose import forward_pose, with_tool
from station.compensate.targets import Targets
from station.compensate.terms import commanded_joints_rad, terms_note
from station.errors import StationError
from station.model.calibration import Calibration
from station.model.kinematics import Geometry
from station.robots import PlausibleCorrection, Robot

LARGE_CORRECTION_DEG = 3.0  # a correction this large means the target is near a singularity

# Status per target, worst first; the first three mean "not compensated", "implausible"
# (a correction beyond the robot file's [plausible_correction]) is not compensated either
# unless forced.
NOT_COMPENSATED = ("unreachable", "outside_limits", "not_converged")
IMPLAUSIBLE = "implausible"
STATUSES = (*NOT_COMPENSATED, IMPLAUSIBLE, "outside_envelope", "near_singularity", "ok")


@dataclass
class Compensation:
    """Per-target results (N rows), angles in deg, lengths in mm; NaN where not computed."""

    targets: Targets
    tool: Tool
    nominal_deg: np.ndarray  # (N, 6) q: the nominal joints of the intended target
    corrected_deg: np.ndarray  # (N, 6) q'
    correction_mm: np.ndarray  # (N,) |p_nominal(q') - p_nominal(q)| at the flange
    residual_mm: np.ndarray  # (N,) |p_calibrated(q') - p*| at the TCP
    residual_deg: np.ndarray  # (N,) angle of R_calibrated(q') R*^T
    reachable: np.ndarray  # (N,) bool
    converged: np.ndarray  # (N,) bool
    within_limits: np.ndarray  # (N,) bool: q and q' inside the joint limits
    in_envelope: np.ndarray | None  # (N,) bool, None when the calibration records none
    robtarget_mm: np.ndarray  # (N, 3) FK_nominal(q') * tool position
    robtarget_quaternion: np.ndarray  # (N, 4) w, x, y, z of the TCP frame
    robtarget_conf: np.ndarray  # (N, 4) int confdata of q'
    problems: list[tuple[int, str, str]] = field(default_factory=list)  # (row, status, text)
    terms_note: str = ""  # what the joint term families compensate, and how to approach
    limit: PlausibleCorrection | None = None  # the largest plausible correction applied
    force: bool = False  # implausible targets are compensated too (--force)
    calibration_refusal: str = ""  # why the calibration was refused, overridden by force

    @property
    def correction_deg(self) -> np.ndarray:
        return self.corrected_deg - self.nominal_deg

    @property
    def status(self) -> list[str]:
        worst = ["ok"] * self.targets.n_targets
        for row, status, _ in self.problems:
            if STATUSES.index(status) < STATUSES.index(worst[row]):
                worst[row] = status
        return worst

    @property
    def compensated(self) -> np.ndarray:
        """(N,) bool: the target has corrected joints the controller is given (an
        implausible one only when forced)."""
        return np.array([is_compensated(s, self.force) for s in self.status])


def is_compensated(status: str, force: bool = False) -> bool:
    """A target of this worst status goes into the module (implausible: only forced)."""
    return status not in NOT_COMPENSATED and (status != IMPLAUSIBLE or force)


def _within(robot: Robot, joints_deg: np.ndarray) -> np.ndarray:
    return np.all(
        (joints_deg >= robot.joint_min_deg - 1e-9) & (joints_deg <= robot.joint_max_deg + 1e-9),
        axis=1,
    )


def _singularity_hint(robot: Robot, joints_deg: np.ndarray) -> str:
    """Which singularity a pose is near, for the message of a target that failed."""
    psi = joints_deg[2] + np.degrees(np.arctan2(robot.d_mm[3], robot.a_mm[2]))
    if abs(psi) < 15.0:
        return " (near the elbow singularity: the wrist centre on the line of the lower arm)"
    if abs(joints_deg[4]) < 5.0:
        return " (near the wrist singularity: axis 5 near 0)"
    return ""


def compensate(calibration: Calibration, targets: Targets, tool: Tool, *,
               limit: PlausibleCorrection | None = None, force: bool = False,
               calibration_refusal: str = "") -> Compensation:
    """Corrected joints and robtargets for every target (see the module docstring).
    `limit`: the largest plausible correction (default: the robot file's); `force`:
    implausible targets are compensated too; `calibration_refusal`: the overridden
    refusal of the calibration, for the module's header."""
    if calibration.correction is not None:
        raise StationError(
            f"the calibration ({calibration.method}) has a non-parametric correction that "
            f"inverse kinematics cannot use; compensate needs a kinematic calibration"
        )
    robot = calibration.layout.robot
    ik.check_structure(robot)
    tcp_dh = tool.position_dh_mm(robot.tool0_rz_rad)
    nominal = with_tool(Geometry.nominal(robot), tcp_dh)
    calibrated = with_tool(calibration.layout.geometry(calibration.values), tcp_dh)
    problems: list[tuple[int, str, str]] = []
    intended = _intended(robot, nominal, targets, tool, problems)
    solved = _solve(robot, calibrated, intended, problems)
    q_deg, corrected, rows = intended.q_deg, solved.corrected_deg, intended.rows
    if rows.size:  # with joint term families: the motors whose links reach the IK's (terms.py)
        corrected[rows] = np.degrees(commanded_joints_rad(calibration,
                                                          np.radians(corrected[rows])))
    within_limits = _check_limits(robot, q_deg, corrected, intended.reachable, problems)
    in_envelope = _check_envelope(calibration, q_deg, rows, problems)
    _check_corrections(robot, q_deg, corrected, solved.converged, rows, problems)
    commanded = _robtargets(robot, nominal, tool, q_deg, corrected, rows)
    plausible = limit if limit is not None else robot.plausible_correction
    for row, text in target_problems(plausible, commanded.correction_mm, corrected - q_deg,
                                     rows[solved.converged[rows]]):
        problems.append((row, IMPLAUSIBLE, text))
    problems.sort(key=lambda p: (p[0], STATUSES.index(p[1])))
    return Compensation(
        targets=targets, tool=tool, nominal_deg=q_deg, corrected_deg=corrected,
        correction_mm=commanded.correction_mm, residual_mm=solved.residual_mm,
        residual_deg=solved.residual_deg, reachable=intended.reachable,
        converged=solved.converged, within_limits=within_limits, in_envelope=in_envelope,
        robtarget_mm=commanded.position_mm, robtarget_quaternion=commanded.quaternion,
        robtarget_conf=commanded.conf, problems=problems, terms_note=terms_note(calibration),
        limit=plausible, force=force, calibration_refusal=calibration_refusal,
    )


@dataclass(frozen=True)
class _Intended:
    """The targets as the nominal robot reaches them: joints (deg; NaN where out of reach),
    reachable, and the flange pose (base frame: position mm, rotation) to reproduce."""

    q_deg: np.ndarray
    reachable: np.ndarray
    position_mm: np.ndarray
    rotation: np.ndarray

    @property
    def rows(self) -> np.ndarray:
        return np.flatnonzero(self.reachable)


def _intended(robot: Robot, nominal: Geometry, targets: Targets, tool: Tool,
              problems: list[tuple[int, str, str]]) -> _Intended:
    """Joint targets as given, TCP poses by the nominal closed-form IK with their confdata
    (an "unreachable" problem where it has no solution)."""
    n = targets.n_targets
    if targets.layout == "joints":
        q_deg = np.asarray(targets.joints_deg, float)
        pose = forward_pose(np.radians(q_deg), nominal)
        return _Intended(q_deg, np.ones(n, bool), pose.position_mm, pose.rotation)
    tcp_dh = tool.position_dh_mm(robot.tool0_rz_rad)
    tool_r = tool.rotation_dh(robot.tool0_rz_rad)  # TCP frame in DH frame 6
    target_r = quaternion_to_matrix(targets.quaternion) @ tool_r.T  # flange (DH frame 6)
    target_p = np.asarray(targets.position_mm, float)
    q_rad, reachable = ik.solve(robot, target_r, target_p - target_r @ tcp_dh,
                                       targets.conf)
    q_deg = np.degrees(q_rad)
    for row in np.flatnonzero(~reachable):
        conf = ",".join(str(v) for v in targets.conf[row])
        problems.append((int(row), "unreachable",
                         f"out of reach of the nominal robot with confdata [{conf}]"))
    q_deg[~reachable] = np.nan
    return _Intended(q_deg, reachable, target_p, target_r)


@dataclass(frozen=True)
class _Solved:
    """The calibrated IK's answer per target (NaN where not computed)."""

    corrected_deg: np.ndarray
    residual_mm: np.ndarray
    residual_deg: np.ndarray
    converged: np.ndarray


def _solve(robot: Robot, calibrated: Geometry, intended: _Intended,
           problems: list[tuple[int, str, str]]) -> _Solved:
    """q' for every reachable target, from q (a "not_converged" problem where Newton did
    not get there)."""
    n = intended.q_deg.shape[0]
    solved = _Solved(np.full((n, 6), np.nan), np.full(n, np.nan), np.full(n, np.nan),
                     np.zeros(n, bool))
    rows = intended.rows
    if not rows.size:
        return solved
    result = solve_pose(calibrated, intended.position_mm[rows], intended.rotation[rows],
                        np.radians(intended.q_deg[rows]))
    solved.corrected_deg[rows] = np.degrees(result.joints_rad)
    solved.residual_mm[rows] = result.position_error_mm
    solved.residual_deg[rows] = np.degrees(result.rotation_error_rad)
    solved.converged[rows] = result.converged
    for k, row in enumerate(rows):
        if not result.converged[k]:
            problems.append((int(row), "not_converged", (
                f"the calibrated robot does not reach it in this configuration: "
                f"{result.position_error_mm[k]:.4f} mm, "
                f"{np.degrees(result.rotation_error_rad[k]):.4f} deg left"
                f"{_singularity_hint(robot, intended.q_deg[row])}")))
    return solved


def _check_limits(robot: Robot, q_deg: np.ndarray, corrected: np.ndarray,
                  reachable: np.ndarray, problems: list[tuple[int, str, str]]) -> np.ndarray:
    """(N,) bool: q and q' inside the joint limits ("outside_limits" problems if not)."""
    inside_nominal = _within(robot, np.nan_to_num(q_deg, nan=0.0))
    inside_corrected = _within(robot, np.nan_to_num(corrected, nan=0.0))
    within_limits = reachable & inside_nominal & inside_corrected
    for row in np.flatnonzero(reachable & ~within_limits):
        which = "the target is" if not inside_nominal[row] else "the corrected joints are"
        joints = corrected[row] if inside_nominal[row] else q_deg[row]
        outside = [
            f"q{j + 1}={joints[j]:.3f}"
            for j in range(6)
            if not robot.joint_min_deg[j] <= joints[j] <= robot.joint_max_deg[j]
        ]
        problems.append((int(row), "outside_limits",
                         f"{which} outside the joint limits ({', '.join(outside)} deg)"))
    return within_limits


def _check_envelope(calibration: Calibration, q_deg: np.ndarray, rows: np.ndarray,
                    problems: list[tuple[int, str, str]]) -> np.ndarray | None:
    """(N,) bool: the target's nominal joints q inside the calibration's envelope; None
    when it records none. The envelope holds the measured poses' joint readouts, the
    joints the nominal controller commanded: the space of q, not of q' (q' differs by the
    correction, which `plausibility` bounds)."""
    envelope = getattr(calibration, "envelope", None)
    if envelope is None:
        return None
    in_envelope = np.zeros(q_deg.shape[0], bool)
    if rows.size:
        in_envelope[rows] = envelope.contains(q_deg[rows])
    failed = {row for row, status, _ in problems if status in NOT_COMPENSATED}
    for row in rows:
        if not in_envelope[row]:
            problems.append((int(row), "outside_envelope", "outside the calibration's envelope ("
                             + ("not compensated, and " if row in failed else "compensated, but ")
                             + "the calibration was not measured there)"))
    return in_envelope


def _check_corrections(robot: Robot, q_deg: np.ndarray, corrected: np.ndarray,
                       converged: np.ndarray, rows: np.ndarray,
                       problems: list[tuple[int, str, str]]) -> None:
    """A "near_singularity" problem where a converged correction exceeds
    LARGE_CORRECTION_DEG on some axis."""
    correction = corrected - q_deg
    for row in rows:
        largest = np.nanmax(np.abs(correction[row]))
        if converged[row] and largest > LARGE_CORRECTION_DEG:
            axis = int(np.nanargmax(np.abs(correction[row])))
            problems.append((int(row), "near_singularity", (
                f"large correction {correction[row, axis]:+.3f} deg on axis {axis + 1}"
                f"{_singularity_hint(robot, q_deg[row]) or ' (near a singularity)'}")))


@dataclass(frozen=True)
class _Commanded:
    """What the nominal controller is given: the robtarget of q' (position mm, quaternion,
    confdata) and the correction it makes at the flange (mm)."""

    position_mm: np.ndarray
    quaternion: np.ndarray
    conf: np.ndarray
    correction_mm: np.ndarray


def _robtargets(robot: Robot, nominal: Geometry, tool: Tool, q_deg: np.ndarray,
                corrected: np.ndarray, rows: np.ndarray) -> _Commanded:
    n = q_deg.shape[0]
    commanded = _Commanded(np.full((n, 3), np.nan), np.full((n, 4), np.nan),
                           np.zeros((n, 4), int), np.full(n, np.nan))
    if not rows.size:
        return commanded
    flange = with_tool(nominal, np.zeros(3))
    pose = forward_pose(np.radians(corrected[rows]), nominal)
    commanded.position_mm[rows] = pose.position_mm
    commanded.quaternion[rows] = matrix_to_quaternion(
        pose.rotation @ tool.rotation_dh(robot.tool0_rz_rad))
    commanded.conf[rows] = ik.confdata(robot, np.radians(corrected[rows]))
    before = forward_pose(np.radians(q_deg[rows]), flange).position_mm
    after = forward_pose(np.radians(corrected[rows]), flange).position_mm
    commanded.correction_mm[rows] = np.linalg.norm(after - before, axis=1)
    return commanded
