"""Issue 24 on `identify` and `evaluate`: one default model, said in --help and on the
output; an existing CAL.json or EVAL.json is not replaced without --force; an edited
calibration is refused and one without a digest warned about; another cell's poses warned
about."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from station.model.data import write_csv
from station.session.pose_files import load_poses
from tests.cli import ROOT, assert_clean_error, station

pytestmark = pytest.mark.system

FAST = ("--method", "slm", "--cv", "0")
SIM_SESSION = ROOT / "recordings" / "sim_irb120_seed0.h5"


def cli(capsys, *args) -> tuple[int, str, str]:
    from station.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def sim_cal(tmp_path_factory) -> Path:
    """The recorded virtual cell's calibration (default model)."""
    path = tmp_path_factory.mktemp("sim") / "cal.json"
    result = station("identify", SIM_SESSION, *FAST, "--out", path)
    assert result.returncode == 0, result.stderr
    return path


def test_one_default_model_said_in_help(capsys):
    for command in ("identify", "certify"):
        result = station(command, "--help")
        assert "default cartesian" in " ".join(result.stdout.split()), command
        assert "without x,y,z" in " ".join(result.stdout.split()), command


def test_the_default_is_cartesian_and_joints_for_data_without_xyz(sim_cal, tmp_path,
                                                                  robotcali_csv, capsys):
    assert json.loads(sim_cal.read_text())["model"] == "cartesian"
    data = load_poses(robotcali_csv)
    no_xyz = tmp_path / "no-xyz.csv"
    write_csv(type(data)(data.joints_deg, data.length_mm), no_xyz)
    code, out, err = cli(capsys, "identify", no_xyz, *FAST, "--out", tmp_path / "j.json")
    assert code == 0, err
    assert f"model: joints ({no_xyz} has no controller positions x,y,z" in out
    assert json.loads((tmp_path / "j.json").read_text())["model"] == "joints"


def test_an_existing_calibration_is_replaced_with_force_only(tmp_path, robotcali_csv, capsys):
    out = tmp_path / "cal.json"
    assert cli(capsys, "identify", robotcali_csv, *FAST, "--out", out)[0] == 0
    first = out.read_text()
    result = station("identify", robotcali_csv, "--method", "lm", "--cv", "0", "--out", out)
    assert_clean_error(result, str(out), "already exists", "--force")
    assert out.read_text() == first
    assert cli(capsys, "identify", robotcali_csv, "--method", "lm", "--cv", "0", "--out", out,
               "--force")[0] == 0
    assert json.loads(out.read_text())["method"] == "lm"


def test_evaluate_refuses_an_edited_calibration_and_warns_without_digest(sim_cal, tmp_path):
    """Issue 24: a hand-edited CAL exited 0 with no warning."""
    doc = json.loads(sim_cal.read_text())
    doc["parameters"][0]["deviation"] += 0.01
    edited = tmp_path / "edited.json"
    edited.write_text(json.dumps(doc))
    result = station("evaluate", edited, SIM_SESSION, "--out", tmp_path / "e.json")
    assert_clean_error(result, str(edited), "does not match its digest")
    assert not (tmp_path / "e.json").exists()
    doc = json.loads(sim_cal.read_text())
    del doc["digest"]
    bare = tmp_path / "bare.json"
    bare.write_text(json.dumps(doc))
    result = station("evaluate", bare, SIM_SESSION, "--out", tmp_path / "b.json")
    assert result.returncode == 0, result.stderr
    warnings = [line for line in result.stderr.splitlines() if "no digest" in line]
    assert len(warnings) == 1 and warnings[0].startswith(f"warning: {bare} has no digest")
    evaluation = json.loads((tmp_path / "b.json").read_text())
    assert evaluation["digest_stored"] is False
    assert evaluation["calibration_digest"] == json.loads(sim_cal.read_text())["digest"]


def test_evaluate_warns_about_another_cells_poses(sim_cal, tmp_path, robotcali_csv):
    """Issue 24: the virtual cell's calibration on the RobotCali poses exited 0 silently
    (every pose is inside its joint-space envelope; the anchor fit says they are foreign)."""
    out = tmp_path / "foreign.json"
    result = station("evaluate", sim_cal, robotcali_csv, "--out", out)
    assert result.returncode == 0, result.stderr
    lines = [line for line in result.stderr.splitlines() if "another cell" in line]
    assert len(lines) == 1 and lines[0].startswith("warning: these poses look like another "
                                                   "cell's"), result.stderr
    refit = json.loads(out.read_text())["anchor_refit"]
    assert refit["foreign"] is True and refit["anchor_shift_mm"] > 100
    same = station("evaluate", sim_cal, SIM_SESSION, "--out", tmp_path / "same.json")
    assert same.returncode == 0 and "another cell" not in same.stderr
    assert json.loads((tmp_path / "same.json").read_text())["anchor_refit"]["foreign"] is False
