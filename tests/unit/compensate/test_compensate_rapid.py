"""Compensated.mod: golden file, and every declaration parsed back against compensated.csv."""

from __future__ import annotations

import csv
import datetime as dt
import io
import os
import re
from pathlib import Path

import numpy as np
import pytest

from station.compensate import ik
from station.compensate.apply import compensate
from station.compensate.frames import Tool, matrix_to_quaternion, parse_tool, quaternion_to_matrix
from station.compensate.output import csv_text
from station.compensate.pose import forward_pose, with_tool
from station.compensate.rapid import module_text
from station.compensate.targets import read_targets
from station.model.kinematics import Geometry
from station.robots import load_robot
from tests.compensation import truth_calibration

GOLDEN = Path(__file__).parent / "golden" / "Compensated.mod"
ROBOT = load_robot("irb120")
WRITTEN_AT = dt.datetime(2026, 1, 2, 3, 4, 5, tzinfo=dt.UTC)
NUMBER = r"[-+0-9.Ee]+"
JOINTTARGET = re.compile(
    rf"^\s*CONST jointtarget jt_(\w+) := \[\[({NUMBER}(?:,{NUMBER}){{5}})\],"
    rf"\[9E9,9E9,9E9,9E9,9E9,9E9\]\];$"
)
ROBTARGET = re.compile(
    rf"^\s*CONST robtarget (\w+) := \[\[({NUMBER}(?:,{NUMBER}){{2}})\],"
    rf"\[({NUMBER}(?:,{NUMBER}){{3}})\],\[(-?\d+,-?\d+,-?\d+,[0-7])\],"
    rf"\[9E9,9E9,9E9,9E9,9E9,9E9\]\];$"
)

JOINT_TARGETS = """name,q1,q2,q3,q4,q5,q6
home,0,0,0,0,30,0
p10,10,20,-30,40,-50,60
p20,-120.5,35,20,-150,80,-300
p30,150,-40,-100,100,-20,390
far,170,0,0,0,30,0
"""


def _pose_targets(tmp_path: Path, tool: Tool) -> Path:
    """Flange-pose targets made from joint targets with the nominal model and `tool`."""
    rng = np.random.default_rng(3)
    q = rng.uniform(ROBOT.joint_min_deg + 5, ROBOT.joint_max_deg - 5, (12, 6))
    q[:, 2] = rng.uniform(-60, 60, 12)  # clear of the elbow singularity
    q[:, 4] = rng.uniform(20, 100, 12) * rng.choice([-1, 1], 12)
    rz = ROBOT.tool0_rz_rad
    pose = forward_pose(np.radians(q), with_tool(Geometry.nominal(ROBOT), tool.position_dh_mm(rz)))
    quaternion = matrix_to_quaternion(pose.rotation @ tool.rotation_dh(rz))
    conf = ik.confdata(ROBOT, np.radians(q))
    lines = ["name,x,y,z,qw,qx,qy,qz,cf1,cf4,cf6,cfx"]
    for k in range(12):
        values = [*pose.position_mm[k], *quaternion[k]]
        lines.append(",".join([f"t{k}", *(repr(float(v)) for v in values),
                               *(str(c) for c in conf[k])]))
    path = tmp_path / "poses.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _module_and_csv(tmp_path: Path, text: str | None = None, tool: Tool | None = None,
                    force: bool = True):
    """The module and CSV of the truth (seed 2) for `text` (None: pose targets); `force`
    writes the implausible targets too (p30's wrist needs 1.6 deg), with their comment."""
    path = tmp_path / "targets.csv"
    if text is not None:
        path.write_text(text, encoding="utf-8")
    calibration = truth_calibration(seed=2)
    tool = tool or parse_tool("hook", calibration.values[27:30], ROBOT.tool0_rz_rad)
    if text is None:
        path = _pose_targets(tmp_path, tool)
    result = compensate(calibration, read_targets(path), tool, force=force)
    module = module_text(
        result, calibration_digest="0" * 64, robot_serial="virtual-0", robot_model=ROBOT.model,
        calibration_name="cal.json", written_at=WRITTEN_AT,
    )
    return result, module, list(csv.DictReader(io.StringIO(csv_text(result))))


def test_module_matches_the_golden_file(tmp_path):
    _, module, _ = _module_and_csv(tmp_path, JOINT_TARGETS)
    if os.environ.get("STATION_UPDATE_GOLDEN"):
        GOLDEN.write_text(module, encoding="utf-8")
    assert module == GOLDEN.read_text(encoding="utf-8")


def _parse(module: str) -> tuple[dict[str, list[float]], dict[str, tuple]]:
    joints, robtargets = {}, {}
    lines = module.splitlines()
    assert lines[0] == "MODULE Compensated" and lines[-1] == "ENDMODULE"
    for line in lines[1:-1]:
        if line.strip().startswith("!"):
            continue
        if match := JOINTTARGET.match(line):
            joints[match[1]] = [float(v) for v in match[2].split(",")]
        elif match := ROBTARGET.match(line):
            robtargets[match[1]] = (
                [float(v) for v in match[2].split(",")],
                [float(v) for v in match[3].split(",")],
                [int(v) for v in match[4].split(",")],
            )
        else:
            pytest.fail(f"not a comment or a CONST declaration: {line!r}")
    return joints, robtargets


@pytest.mark.parametrize("layout", ["joints", "pose"])
def test_every_declaration_parses_back_to_compensated_csv(tmp_path, layout):
    text = JOINT_TARGETS if layout == "joints" else None
    result, module, rows = _module_and_csv(tmp_path, text)
    joints, robtargets = _parse(module)
    compensated = [row for row in rows
                   if row["status"] in ("ok", "near_singularity", "implausible")]
    assert [r["name"] for r in compensated] == list(joints) == list(robtargets)
    skipped = [row["name"] for row in rows if row not in compensated]
    for name in skipped:
        assert f"! not compensated: {name} (" in module
    if layout == "joints":
        assert skipped == ["far"]  # q1 = 170 deg is outside the limits
    for row in compensated:
        name = row["name"]
        expected = [float(row[f"q{j}_c"]) for j in range(1, 7)]
        np.testing.assert_allclose(joints[name], expected, atol=0.6e-6)
        position, quaternion, conf = robtargets[name]
        np.testing.assert_allclose(position, [float(row[c]) for c in ("x_c", "y_c", "z_c")],
                                   atol=0.6e-4)
        assert abs(np.linalg.norm(quaternion) - 1.0) < 1e-7
        csv_quaternion = [float(row[c]) for c in ("qw_c", "qx_c", "qy_c", "qz_c")]
        np.testing.assert_allclose(quaternion, csv_quaternion, atol=0.6e-8)
        assert conf == [int(row[c]) for c in ("cf1_c", "cf4_c", "cf6_c", "cfx_c")]


def test_the_controller_turns_the_robtargets_back_into_the_corrected_joints(tmp_path):
    """The nominal IK (what the controller does with a robtarget and tooldata) of each
    robtarget gives the jointtarget; and those joints put the true TCP on the input pose."""
    calibration = truth_calibration(seed=2)
    tool = Tool(np.array([10.0, -20.0, 150.0]), np.array([0.9238795, 0.0, 0.3826834, 0.0]), "given")
    result, module, rows = _module_and_csv(tmp_path, None, tool)
    joints, robtargets = _parse(module)
    assert len(joints) == 12
    rz = ROBOT.tool0_rz_rad
    for name, (position, quaternion, conf) in robtargets.items():
        tcp_r = quaternion_to_matrix(np.array(quaternion))
        flange_r = tcp_r @ tool.rotation_dh(rz).T
        flange_p = np.array(position) - flange_r @ tool.position_dh_mm(rz)
        q, ok = ik.solve(ROBOT, flange_r[None], flange_p[None], np.array([conf]))
        assert ok[0]
        np.testing.assert_allclose(np.degrees(q[0]), joints[name], atol=1e-4)
    # and the true robot at the corrected joints is where the targets said
    targets = read_targets(tmp_path / "poses.csv")
    calibrated = with_tool(calibration.layout.geometry(calibration.values),
                           tool.position_dh_mm(rz))
    reached = forward_pose(np.radians(result.corrected_deg), calibrated)
    np.testing.assert_allclose(reached.position_mm, targets.position_mm, atol=1e-6)
    reached_q = matrix_to_quaternion(reached.rotation @ tool.rotation_dh(rz))
    np.testing.assert_allclose(np.abs(np.sum(reached_q * targets.quaternion, axis=1)), 1.0,
                               atol=1e-12)


def test_targets_outside_the_envelope_are_compensated_and_flagged(tmp_path):
    from station.model.envelope import Envelope

    training = np.array([[0, 0, 0, 0, 30, 0], [10, 20, -30, 40, -50, 60]], float)
    training = np.concatenate([training + d for d in np.linspace(-3, 3, 7)])
    calibration = truth_calibration(seed=2, envelope=Envelope.from_joints(training))
    path = tmp_path / "t.csv"
    path.write_text("name,q1,q2,q3,q4,q5,q6\ninside,0,0,0,0,30,0\n"
                    "outside,-120.5,35,20,-150,80,-300\n", encoding="utf-8")
    result = compensate(calibration, read_targets(path), Tool.flange())
    assert result.in_envelope.tolist() == [True, False]
    assert result.status == ["ok", "outside_envelope"]
    assert result.compensated.all()
    rows = list(csv.DictReader(io.StringIO(csv_text(result))))
    assert [r["in_envelope"] for r in rows] == ["true", "false"]
    assert [p[1] for p in result.problems] == ["outside_envelope"]


def test_a_target_that_was_not_compensated_is_not_called_compensated(tmp_path):
    """Issue 24: "outside the envelope (compensated, but ...)" was said of targets that were
    not compensated (here: beyond axis 1's limit)."""
    from station.model.envelope import Envelope

    training = np.concatenate([np.array([[0, 0, 0, 0, 30, 0]], float) + d
                               for d in np.linspace(-3, 3, 7)])
    calibration = truth_calibration(seed=2, envelope=Envelope.from_joints(training))
    path = tmp_path / "t.csv"
    path.write_text("name,q1,q2,q3,q4,q5,q6\nfar,170,0,0,0,30,0\nnear,40,10,0,0,30,0\n",
                    encoding="utf-8")
    result = compensate(calibration, read_targets(path), Tool.flange())
    assert result.compensated.tolist() == [False, True]
    said = {(row, status): text for row, status, text in result.problems}
    assert "not compensated" in said[(0, "outside_envelope")]
    assert "compensated, but" in said[(1, "outside_envelope")]


def test_a_tool_beyond_the_robots_reach_is_refused():
    from station.errors import StationError

    hook = np.zeros(3)
    tool = parse_tool("0,0,150", hook, ROBOT.tool0_rz_rad, ROBOT.reach_mm)
    assert tool.position_mm.tolist() == [0.0, 0.0, 150.0]
    with pytest.raises(StationError, match=r"--tool '0,0,1e9'.*beyond the robot's reach"):
        parse_tool("0,0,1e9", hook, ROBOT.tool0_rz_rad, ROBOT.reach_mm)
