"""Reference-pose visits end to end: plan --reference-every, the collection flags the
visits, `station info` shows them, the cell's creep shows in them."""

from __future__ import annotations

import json

import numpy as np
import pytest

from station.cli import main
from station.plan.design import PlanSettings, make_plan, read_plan, write_plan
from station.plan.reference import reference_rows
from station.session import PoseFlag, read_poses, read_session

pytestmark = pytest.mark.system


@pytest.fixture(scope="module")
def collected(tmp_path_factory):
    """The 30 poses of a plan with a visit of pose 0 after about every 5 on a cell whose
    cable zero creeps by 0.5 mm over the collection."""
    tmp = tmp_path_factory.mktemp("reference")
    base = tmp / "base.csv"
    write_plan(make_plan(PlanSettings(n=30, seed=3), compare_random=False).joints_deg, base)
    plan = tmp / "plan.csv"
    assert main(["plan", "--from", str(base), "--reference-every", "5", "--out", str(plan)]) == 0
    session = tmp / "s.h5"
    assert main(["collect", "--plan", str(plan), "--out", str(session), "--sim", "--seed", "5",
                 "--time-scale", "0.01", "--unattended", "--faults", "creep=0.5"]) == 0
    return plan, session


def test_the_plan_holds_the_visits_and_the_session_flags_them(collected):
    plan, path = collected
    joints = read_plan(plan)
    visits = np.flatnonzero(reference_rows(joints)).tolist()
    assert joints.shape == (30 + len(visits) - 1, 6)
    # pose 0 first, then a visit near every 5th pose where the moves keep the cable clear
    assert visits[0] == 0 and visits[-1] >= len(joints) - 4 and len(visits) >= 5
    session = read_session(path)
    flagged = np.flatnonzero(session.poses.flags & PoseFlag.REFERENCE)
    assert session.poses.plan_index[flagged].tolist() == visits
    data = read_poses(path)
    assert data.reference is not None and data.reference.sum() == len(visits)
    assert np.all(np.diff(data.time_s) > 0)
    visits = data.length_mm[data.reference]
    # the creep (0.5 mm over the collection, a warm-up) is in the visits, far above the noise
    assert 0.3 < visits[-1] - visits[0] < 0.6


def test_info_shows_the_reference_visits(collected, capsys):
    plan, path = collected
    visits = ",".join(str(r) for r in np.flatnonzero(reference_rows(read_plan(plan))))
    assert main(["info", str(path)]) == 0
    out = capsys.readouterr().out
    n = len(visits.split(","))
    assert f"reference  {n} visits of the reference pose, rows {visits};" in out
    assert main(["info", str(path), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["reference_visits"]["n"] == n
    assert doc["flags"]["REFERENCE"] == n


def test_identify_finds_the_creep_from_the_visits(collected, tmp_path):
    _, path = collected
    out = tmp_path / "cal.json"
    assert main(["identify", str(path), "--model", "cartesian", "--cv", "0",
                 "--out", str(out)]) == 0
    drift = json.loads(out.read_text())["drift"]
    assert drift["status"] == "found", drift["message"]
    assert 0.3 < drift["range_mm"] < 0.6


def test_a_drift_corrected_calibration_certifies_against_its_session(collected, tmp_path):
    _, path = collected
    cal = tmp_path / "cal.json"
    assert main(["identify", str(path), "--model", "cartesian", "--cv", "5",
                 "--out", str(cal)]) == 0
    out = tmp_path / "cert"
    code = main(["certify", str(path), "--cal", str(cal), "--cv", "5", "--out", str(out)])
    assert code in (0, 1)  # written (the verdict is not this test's business)
    doc = json.loads((out / "certificate.json").read_text())
    assert doc["robustness"]["drift"]["status"] == "found"
    assert main(["verify", str(out / "certificate.json"), str(path)]) == 0
