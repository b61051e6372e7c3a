"""Compensation on the robot files beyond the IRB 120: a calibration of one robot never
compensates another's targets; a calibration of an IRB 4600 compensates IRB 4600 targets
through the family's IK."""

from __future__ import annotations

import csv
import json
from pathlib import Path

from station.model.digest import with_digest
from station.sim.truth import make_truth
from tests.cli import assert_clean_error, station
from tests.compensation import calibration_of, write_truth_calibration

JOINTS = "name,q1,q2,q3,q4,q5,q6\nhome,0,0,0,0,30,0\np10,10,20,-30,40,-50,60\n"


def _truth_calibration(path: Path, key: str) -> Path:
    truth = make_truth(2, [1400.0, -1000.0, 0.0], [50.0, 0.0, 90.0], -50.0, robot=key)
    path.write_text(json.dumps(with_digest(calibration_of(truth).to_json())), encoding="utf-8")
    return path


def test_another_robots_calibration_is_refused_both_ways(tmp_path):
    targets = tmp_path / "t.csv"
    targets.write_text(JOINTS, encoding="utf-8")
    irb120 = write_truth_calibration(tmp_path / "cal120.json", seed=0)
    irb4600 = _truth_calibration(tmp_path / "cal4600.json", "irb4600")
    assert_clean_error(station("compensate", irb120, targets, "--out", tmp_path / "o",
                               "--robot", "irb4600"),
                       "a calibration of robot 'irb120' (ABB IRB 120), not of 'irb4600'")
    assert_clean_error(station("compensate", irb4600, targets, "--out", tmp_path / "o",
                               "--robot", "irb120"),
                       "a calibration of robot 'irb4600' (ABB IRB 4600-60/2.05), not of "
                       "'irb120'")
    assert not (tmp_path / "o").exists()


def test_an_irb4600_calibration_compensates_irb4600_targets(tmp_path):
    targets = tmp_path / "t.csv"
    targets.write_text(JOINTS, encoding="utf-8")
    cal = _truth_calibration(tmp_path / "cal.json", "irb4600")
    result = station("compensate", cal, targets, "--out", tmp_path / "o", "--robot", "irb4600")
    assert result.returncode == 0, result.stderr
    with (tmp_path / "o" / "compensated.csv").open(encoding="utf-8") as handle:
        rows = list(csv.DictReader(handle))
    assert [r["name"] for r in rows] == ["home", "p10"]
    module = (tmp_path / "o" / "Compensated.mod").read_text(encoding="utf-8")
    assert "robtarget" in module and "jointtarget" in module
