"""Robot identity on a calibration: CAL.json carries the session's robot serial, controller
and its digest; `station evaluate` refuses a session of another robot unless --other-robot."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from station.model.digest import calibration_digest
from tests.cli import assert_clean_error, station
from tests.conftest import FIXTURES

pytestmark = pytest.mark.system
TEST10 = FIXTURES / "robotcali" / "robotcali_test10.csv"


def cli(*args) -> tuple[int, str]:
    """`station ARGS` in this process: (exit code, stderr)."""
    import contextlib
    import io

    from station.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main([str(a) for a in args])
    return code, err.getvalue()


def imported(csv: Path, out: Path, serial: str) -> Path:
    code, err = cli("import", csv, "--out", out, "--robot-serial", serial,
                    "--controller", "IRC5 Compact")
    assert code == 0, err
    return out


@pytest.fixture(scope="module")
def cal(tmp_path_factory, robotcali_csv) -> Path:
    work = tmp_path_factory.mktemp("identity")
    session = imported(robotcali_csv, work / "train.h5", "120-500123")
    out = work / "cal.json"
    code, err = cli("identify", session, "--method", "slm", "--cv", "0", "--out", out)
    assert code == 0, err
    return out


def test_calibration_carries_robot_identity_and_digest(cal):
    doc = json.loads(cal.read_text())
    assert doc["robot_serial"] == "120-500123"
    assert doc["controller"] == "IRC5 Compact"
    assert doc["digest"] == calibration_digest(doc)


def test_evaluate_refuses_another_robot_unless_told(cal, tmp_path):
    other = imported(TEST10, tmp_path / "other.h5", "120-999999")
    out = tmp_path / "eval.json"
    refused = station("evaluate", cal, other, "--out", out)
    assert_clean_error(refused, "120-500123", "120-999999", "--other-robot")
    assert not out.exists()
    code, err = cli("evaluate", cal, other, "--out", out, "--other-robot")
    assert code == 0, err
    check = json.loads(out.read_text())["robot_check"]
    assert check == {"calibration_robot_serial": "120-500123", "robot_serial": "120-999999",
                     "same_robot": False, "other_robot": True}


def test_evaluate_same_robot_and_csv(cal, tmp_path):
    same = imported(TEST10, tmp_path / "same.h5", "120-500123")
    out = tmp_path / "eval.json"
    assert cli("evaluate", cal, same, "--out", out)[0] == 0
    assert json.loads(out.read_text())["robot_check"]["same_robot"] is True
    assert cli("evaluate", cal, TEST10, "--out", out)[0] == 0  # CSV: no serial
    assert json.loads(out.read_text())["robot_check"]["same_robot"] is None
