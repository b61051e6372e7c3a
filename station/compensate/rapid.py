"""Compensated.mod: the corrected targets as a RAPID program module.

One `CONST jointtarget jt_<name>` (for MoveAbsJ: the corrected joints, exactly) and one
`CONST robtarget <name>` (for MoveJ/MoveL: the nominal pose of the corrected joints with
their confdata, so that the controller's own inverse kinematics returns the corrected
joints) per compensated target, in input order. RAPID conventions (RAPID reference,
data types jointtarget, robtarget, orient, confdata, extjoint): joints in deg, positions
in mm in wobj0 (the base frame), orientation as the unit quaternion [q1, q2, q3, q4] =
[w, x, y, z], confdata [cf1, cf4, cf6, cfx], unused external axes 9E9. Targets that could
not be compensated (or were refused as implausible) are listed in a comment, not declared;
an implausible target written with --force has a comment line before its declarations
saying so, and a calibration refused but forced is named in the header.

The header comment names the calibration (its SHA-256 digest), the robot serial, the date
(UTC), the TCP the robtargets are for (use the same tooldata in the move instructions) and
what the compensation is based on.
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Sequence

import numpy as np

from station import __version__
from station.compensate.apply import IMPLAUSIBLE, Compensation

MODULE_NAME = "Compensated"
EXTERNAL_AXES = "[9E9,9E9,9E9,9E9,9E9,9E9]"
JOINT_DECIMALS = 6  # deg
POSITION_DECIMALS = 4  # mm
QUATERNION_DECIMALS = 8


def _numbers(values: Sequence[float], decimals: int) -> str:
    text = []
    for v in values:
        s = f"{float(v):.{decimals}f}"
        text.append("0" if float(s) == 0 else s)  # no "-0.000000"
    return ",".join(text)


def jointtarget(joints_deg: Sequence[float]) -> str:
    return f"[[{_numbers(joints_deg, JOINT_DECIMALS)}],{EXTERNAL_AXES}]"


def robtarget(
    position_mm: Sequence[float], quaternion: Sequence[float], conf: Sequence[int]
) -> str:
    q = np.asarray(quaternion, float)
    q = q / np.linalg.norm(q)
    conf_text = ",".join(str(int(c)) for c in conf)
    return (
        f"[[{_numbers(position_mm, POSITION_DECIMALS)}],[{_numbers(q, QUATERNION_DECIMALS)}],"
        f"[{conf_text}],{EXTERNAL_AXES}]"
    )


def module_text(
    compensation: Compensation,
    *,
    calibration_digest: str,
    robot_serial: str | None,
    robot_model: str,
    calibration_name: str,
    written_at: dt.datetime | None = None,
) -> str:
    """The whole module as text (CRLF-free, one declaration per line)."""
    when = (written_at or dt.datetime.now(dt.UTC)).strftime("%Y-%m-%d %H:%M:%S UTC")
    names = compensation.targets.names
    ok = compensation.compensated
    tool = compensation.tool
    lines = [
        f"MODULE {MODULE_NAME}",
        f"    ! Compensated targets written by station {__version__} on {when}",
        f"    ! calibration {calibration_name}, SHA-256 {calibration_digest}",
        f"    ! robot {robot_model}, serial {robot_serial or 'not recorded'}",
        f"    ! robtargets are for the TCP {tool.rapid()} in tool0 ({tool.source}): use the "
        "same tooldata in MoveJ/MoveL",
        "    ! jt_<name>: corrected joints for MoveAbsJ; <name>: their nominal pose for "
        "MoveJ/MoveL",
        "    ! Positions are compensated within the calibration's envelope; orientation comes "
        "from the",
        "    ! kinematic model (a single cable does not measure it); payload deflection and "
        "temperature are not compensated." if not compensation.terms_note else
        "    ! kinematic model (a single cable does not measure it); temperature is not "
        "compensated.",
        *([f"    ! {compensation.terms_note}"] if compensation.terms_note else []),
        *_refusal_lines(compensation),
        f"    ! {int(ok.sum())} of {len(names)} targets compensated",
    ]
    for row in np.flatnonzero(~ok):
        lines.append(f"    ! not compensated: {names[row]} ({compensation.status[row]})")
    for row in np.flatnonzero(ok):
        name = names[row]
        lines += [f"    ! {name} {IMPLAUSIBLE} (written with --force): {text}"
                  for r, status, text in compensation.problems
                  if r == row and status == IMPLAUSIBLE]
        lines.append(
            f"    CONST jointtarget jt_{name} := {jointtarget(compensation.corrected_deg[row])};"
        )
        lines.append(
            f"    CONST robtarget {name} := "
            + robtarget(
                compensation.robtarget_mm[row],
                compensation.robtarget_quaternion[row],
                compensation.robtarget_conf[row],
            )
            + ";"
        )
    lines.append("ENDMODULE")
    return "\n".join(lines) + "\n"


def _refusal_lines(compensation: Compensation) -> list[str]:
    """The header's lines on an overridden refusal (none when nothing was refused)."""
    lines = []
    if compensation.calibration_refusal:
        lines.append("    ! CALIBRATION REFUSED, written with --force: "
                     f"{compensation.calibration_refusal}")
    n = sum(status == IMPLAUSIBLE for status in compensation.status)
    if n and compensation.force:
        lines.append(f"    ! {n} implausible target(s) written with --force: a correction "
                     "beyond the robot file's [plausible_correction] (see each target)")
    return lines
