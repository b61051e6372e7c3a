"""`station compensate`: outputs, per-target problems, exit codes and bad input."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from station.cli import main
from tests.cli import assert_clean_error, station
from tests.compensation import write_truth_calibration

JOINTS = "name,q1,q2,q3,q4,q5,q6\nhome,0,0,0,0,30,0\np10,10,20,-30,40,-50,60\n"
POSES = (
    "name,x,y,z,qw,qx,qy,qz,cf1,cf4,cf6,cfx\n"
    "a,364.3538,0,594,0.5,0,0.8660254,0,0,0,0,0\n"
    "b,300,100,500,0,0,1,0,0,0,0,0\n"
)


@pytest.fixture
def cal(tmp_path: Path) -> Path:
    return write_truth_calibration(tmp_path / "cal.json", seed=0)


def _write(path: Path, text: str) -> Path:
    path.write_text(text, encoding="utf-8")
    return path


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_compensate_writes_the_three_files(tmp_path, cal):
    targets = _write(tmp_path / "t.csv", JOINTS)
    out = tmp_path / "out"
    result = station("compensate", cal, targets, "--out", out, "--tool", "hook")
    assert result.returncode == 0, result.stderr
    assert result.stderr == ""
    assert "2 of 2 targets compensated" in result.stdout
    assert "a single cable does not measure it" in result.stdout
    assert sorted(p.name for p in out.iterdir()) == [
        "Compensated.mod", "compensated.csv", "compensation.json"]
    rows = list(csv.DictReader((out / "compensated.csv").open()))
    assert [r["name"] for r in rows] == ["home", "p10"]
    assert list(rows[0])[:13] == ["name", "q1", "q2", "q3", "q4", "q5", "q6",
                                  "q1_c", "q2_c", "q3_c", "q4_c", "q5_c", "q6_c"]
    assert all(r["status"] == "ok" and r["converged"] == "true" for r in rows)
    assert all(float(r["residual_mm"]) < 1e-6 and 0.05 < float(r["correction_mm"]) < 5
               for r in rows)
    summary = json.loads((out / "compensation.json").read_text())
    doc = json.loads(cal.read_text())
    assert summary["calibration"]["digest"] == doc["digest"]
    assert summary["calibration"]["robot_serial"] == "virtual-0"
    assert summary["tool"]["source"] == "hook" and summary["n_compensated"] == 2
    module = (out / "Compensated.mod").read_text()
    assert doc["digest"] in module and "serial virtual-0" in module


def test_targets_that_cannot_be_compensated_are_reported_and_the_rest_written(
    tmp_path, cal, capsys
):
    targets = _write(tmp_path / "t.csv", JOINTS + "far,170,0,0,0,30,0\n")
    code, out, err = _run(capsys, "compensate", cal, targets, "--out", tmp_path / "o")
    assert code == 1
    assert err.splitlines() == [
        "station: far (row 4): outside_limits: the target is outside the joint limits "
        "(q1=170.000 deg)"]
    assert "2 of 3 targets compensated" in out
    assert "CONST robtarget p10 :=" in (tmp_path / "o" / "Compensated.mod").read_text()


def test_a_pose_out_of_reach_is_bad_input_but_the_others_are_written(tmp_path, cal, capsys):
    targets = _write(tmp_path / "t.csv", POSES + "c,2000,0,500,0,0,1,0,0,0,0,0\n")
    code, out, err = _run(capsys, "compensate", cal, targets, "--out", tmp_path / "o")
    assert code == 2
    assert err.splitlines() == [
        "station: c (row 4): unreachable: out of reach of the nominal robot with confdata "
        "[0,0,0,0]"]
    rows = list(csv.DictReader((tmp_path / "o" / "compensated.csv").open()))
    assert [r["status"] for r in rows] == ["ok", "ok", "unreachable"]
    assert rows[2]["q1_c"] == ""


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("name,a,b,c\nx,1,2,3\n", "is neither target layout"),
        ("x,y,z,qw,qx,qy,qz,cf1,cf4,cf6,cfx\n374,0,630,0,0,0,0,0,0,0,0\n", "has norm 0"),
        ("name,q1,q2,q3,q4,q5,q6\n1st,0,0,0,0,30,0\n", "is not a RAPID identifier"),
        ("name,q1,q2,q3,q4,q5,q6\nP1,0,0,0,0,30,0\np1,0,0,0,0,30,0\n", "repeats row 2"),
        ("q1,q2,q3,q4,q5,q6\n0,0,zero,0,30,0\n", "'zero' is not a number"),
    ],
)
def test_bad_targets_are_one_line_and_nothing_is_written(tmp_path, cal, capsys, text, needle):
    targets = _write(tmp_path / "t.csv", text)
    code, out, err = _run(capsys, "compensate", cal, targets, "--out", tmp_path / "o")
    assert code == 2 and len(err.splitlines()) == 1 and needle in err, err
    assert not (tmp_path / "o").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cal.json", "t.csv"]


def test_a_calibration_of_another_robot_is_refused(tmp_path, cal, capsys):
    targets = _write(tmp_path / "t.csv", JOINTS)
    code, _, err = _run(capsys, "compensate", cal, targets, "--out", tmp_path / "o",
                        "--robot", "irb140")
    assert code == 2 and "a calibration of robot 'irb120' (ABB IRB 120), not of 'irb140'" in err
    doc = json.loads(cal.read_text())
    doc["robot"] = "irb140"
    other = _write(tmp_path / "other.json", json.dumps(doc))
    result = station("compensate", other, targets, "--out", tmp_path / "o")
    assert_clean_error(result, "unknown robot 'irb140'")
    code, _, err = _run(capsys, "compensate", cal, targets, "--out", tmp_path / "o",
                        "--robot-serial", "virtual-7")
    assert code == 2 and "pass --other-robot" in err
    code, _, err = _run(capsys, "compensate", cal, targets, "--out", tmp_path / "o",
                        "--robot-serial", "virtual-7", "--other-robot")
    assert code == 0, err
    assert not list(tmp_path.glob(".o.*"))  # no staging directory left behind


def test_an_edited_calibration_and_an_existing_output_are_refused(tmp_path, cal, capsys):
    targets = _write(tmp_path / "t.csv", JOINTS)
    doc = json.loads(cal.read_text())
    doc["values"][0] += 0.1
    edited = _write(tmp_path / "edited.json", json.dumps(doc))
    code, _, err = _run(capsys, "compensate", edited, targets, "--out", tmp_path / "o")
    assert code == 2 and "stored digest does not match" in err
    (tmp_path / "o").mkdir()
    (tmp_path / "o" / "keep.txt").write_text("mine")
    code, _, err = _run(capsys, "compensate", cal, targets, "--out", tmp_path / "o")
    assert code == 2 and "already exists and is not empty" in err
    assert [p.name for p in (tmp_path / "o").iterdir()] == ["keep.txt"]
    code, _, err = _run(capsys, "compensate", cal, targets, "--out", tmp_path / "o2",
                        "--tool", "1,2")
    assert code == 2 and "--tool '1,2': expected 3 or 7" in err


def test_the_step_previews_without_writing_then_writes_the_same(tmp_path, cal):
    """`station.run.compensate.compensate_targets` without an output directory is the
    preview a front end shows: per-target results, nothing on disk; with one it writes
    what the preview showed."""
    from station.run.compensate import compensate_targets

    targets = _write(tmp_path / "t.csv", JOINTS + "far,170,0,0,0,30,0\n")
    preview = compensate_targets(cal, targets, "hook")
    assert preview.written_to is None and not list(tmp_path.glob("out*"))
    assert [(t.name, t.status, t.compensated) for t in preview.targets] == [
        ("home", "ok", True), ("p10", "ok", True), ("far", "outside_limits", False)]
    assert preview.targets[2].problems[0].startswith("outside_limits: the target is outside")
    assert 0.05 < preview.targets[1].correction_mm < 5 and preview.exit_code == 1
    written = compensate_targets(cal, targets, "hook", tmp_path / "out")
    assert written.written_to == tmp_path / "out"
    rows = list(csv.DictReader((tmp_path / "out" / "compensated.csv").open()))
    assert [float(r["q2_c"]) for r in rows[:2]] == pytest.approx(
        [t.corrected_deg[1] for t in preview.targets[:2]], abs=1e-4)
