"""`station compensate` on the real IRB 120 data (RobotCali): a calibration beyond its prior
is refused outright, an implausible target is refused, `--force` writes both with their
comments, and the poses a calibration was measured on are inside its envelope."""

from __future__ import annotations

import csv
import json
from pathlib import Path

import pytest

from tests.cli import station
from tests.compensation import write_truth_calibration
from tests.conftest import FIXTURES

pytestmark = pytest.mark.system
ROBOTCALI = FIXTURES / "robotcali" / "robotcali_120.csv"
# joint targets (deg) the unregularised calibration reaches inside the joint limits, and
# one measured pose it does not (its corrected q5 is beyond the limit)
IN_LIMITS = ("name,q1,q2,q3,q4,q5,q6\na,70,24,24,18,77,16\nb,-47,-1,24,-5,67,-1\n"
             "c,-24,7,-9,-37,52,64\nm1,-74.5,33.9,-30.8,-15.1,80.5,-59.7\n")


def _identify(out: Path, *args: str) -> Path:
    result = station("identify", ROBOTCALI, "--out", out, *args, timeout=600)
    assert result.returncode == 0, result.stderr
    return out


def _measured_targets(path: Path) -> Path:
    """The 120 measured joint sets as a TARGETS.csv."""
    with ROBOTCALI.open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    lines = ["name,q1,q2,q3,q4,q5,q6"]
    lines += [",".join([f"pose_{k}", *(r[f"q{j}"] for j in range(1, 7))])
              for k, r in enumerate(rows, start=1)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def unregularised(tmp_path_factory) -> Path:
    """A calibration identified with --prior none: link lengths off by tens of mm."""
    return _identify(tmp_path_factory.mktemp("none") / "cal.json", "--prior", "none")


def test_a_calibration_beyond_its_prior_is_refused_outright(unregularised, tmp_path):
    targets = tmp_path / "t.csv"
    targets.write_text(IN_LIMITS, encoding="utf-8")
    out = tmp_path / "out"
    result = station("compensate", unregularised, targets, "--out", out)
    assert result.returncode == 1, result.stderr
    assert "Traceback" not in result.stderr
    line, = result.stderr.splitlines()
    assert line.startswith("station: cal.json: refused: ") and "prior sigmas" in line
    for name in ("a2 ", "a3 ", "d3 ", "d4 "):  # the link lengths that bent
        assert name in line
    assert "recalibrate" in line and "--force" in line
    assert not out.exists()  # nothing written, so no module to load


def test_force_writes_the_implausible_targets_with_their_comments(unregularised, tmp_path):
    targets = tmp_path / "t.csv"
    targets.write_text(IN_LIMITS, encoding="utf-8")
    out = tmp_path / "out"
    result = station("compensate", unregularised, targets, "--out", out, "--force")
    assert result.returncode == 1, result.stderr  # m1 is still outside the joint limits
    implausible = {line.split(" ")[1] for line in result.stderr.splitlines()
                   if ": implausible: the flange correction " in line}
    assert implausible == {"a", "b", "c", "m1"}
    assert "3 of 4 targets compensated, 3 implausible (written with --force), exit 1" \
        in result.stdout
    module = (out / "Compensated.mod").read_text()
    assert "! CALIBRATION REFUSED, written with --force: " in module
    lines = module.splitlines()
    for name in ("a", "b", "c"):
        comment = next(k for k, line in enumerate(lines) if f"! {name} implausible" in line)
        assert "the flange correction" in lines[comment] and "mm (limit 5 mm)" in lines[comment]
        assert lines[comment + 1].startswith(f"    CONST jointtarget jt_{name} := ")
    assert "jt_m1" not in module and "! not compensated: m1 (outside_limits)" in module
    summary = json.loads((out / "compensation.json").read_text())
    assert summary["forced"] is True and summary["calibration_refused"]
    assert summary["status_counts"] == {"implausible": 3, "outside_limits": 1}


def test_an_implausible_target_is_refused_and_the_others_written(tmp_path):
    cal = write_truth_calibration(tmp_path / "cal.json", seed=0)  # no prior: not judged
    targets = tmp_path / "t.csv"
    targets.write_text("name,q1,q2,q3,q4,q5,q6\nhome,0,0,0,0,30,0\nwrist,10,20,-30,40,3,60\n",
                       encoding="utf-8")
    result = station("compensate", cal, targets, "--out", tmp_path / "out")
    assert result.returncode == 1
    assert [line.split(": ")[2] for line in result.stderr.splitlines()] == [
        "implausible", "near_singularity"]
    assert result.stderr.startswith("station: wrist (row 3): implausible: joint 4 correction")
    assert "1 of 2 targets compensated, 1 implausible, exit 1" in result.stdout
    module = (tmp_path / "out" / "Compensated.mod").read_text()
    assert "jt_home" in module and "jt_wrist" not in module
    assert "! not compensated: wrist (implausible)" in module
    forced = station("compensate", cal, targets, "--out", tmp_path / "forced", "--force")
    assert forced.returncode == 0, forced.stderr
    assert "2 of 2 targets compensated, 1 implausible (written with --force), exit 0" \
        in forced.stdout
    module = (tmp_path / "forced" / "Compensated.mod").read_text()
    assert "! wrist implausible (written with --force): joint 4 correction" in module
    assert "CONST jointtarget jt_wrist" in module


@pytest.mark.parametrize("model", ["cartesian", "joints"])
def test_the_measured_poses_are_inside_the_calibrations_envelope(tmp_path, model):
    cal = _identify(tmp_path / "cal.json", "--model", model)
    doc = json.loads(cal.read_text())
    out = tmp_path / "out"
    # --force: today's default calibration of this data may itself be implausible
    result = station("compensate", cal, _measured_targets(tmp_path / "t.csv"), "--out", out,
                     "--force")
    assert "Traceback" not in result.stderr
    with (out / "compensated.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    used = [r for k, r in enumerate(rows) if k not in set(doc["outliers"])]
    assert len(used) >= 100
    assert all(r["in_envelope"] == "true" for r in used)
    assert "outside_envelope" not in result.stderr
