"""Issue 24: one rule for an output that exists, in every command. A record (a session) is
never overwritten: exit 2, or --force moves it into archived/<UTC time>/ and says where. A
derived file (plan CSV, exported CSV, history CSV) is exit 2, or --force replaces it.
(identify and evaluate: tests/system/identify/test_identify_records.py; certify:
tests/system/certificate/test_certificate_records.py; compensate, check and validate in
their own tests.)"""

from __future__ import annotations

from pathlib import Path

import pytest

from station.model.digest import sha256_file
from station.session import read_session
from tests.cli import assert_clean_error, station

pytestmark = pytest.mark.system

TEST10 = Path(__file__).resolve().parents[3] / "fixtures" / "robotcali" / "robotcali_test10.csv"


def test_import_refuses_an_existing_session_and_force_archives_it(tmp_path, robotcali_csv):
    out = tmp_path / "s.h5"
    assert station("import", robotcali_csv, "--out", out).returncode == 0
    first = sha256_file(out)
    result = station("import", TEST10, "--out", out)
    assert_clean_error(result, str(out), "already exists", "a record, never replaced",
                       "--force")
    assert sha256_file(out) == first
    forced = station("import", TEST10, "--out", out, "--force")
    assert forced.returncode == 0, forced.stderr
    line = forced.stdout.splitlines()[0]
    assert line.startswith(f"archived the old session s.h5 to {tmp_path / 'archived'}/"), line
    archived = Path(line.rsplit(" to ", 1)[1]) / "s.h5"
    assert sha256_file(archived) == first and read_session(archived).n_poses == 120
    assert read_session(out).n_poses == 10


def test_a_bad_csv_leaves_the_session_where_it_is(tmp_path, robotcali_csv):
    out = tmp_path / "s.h5"
    assert station("import", robotcali_csv, "--out", out).returncode == 0
    bad = tmp_path / "bad.csv"
    bad.write_text("q1,q2\n1,2\n")
    assert station("import", bad, "--out", out, "--force").returncode == 2
    assert not (tmp_path / "archived").exists() and read_session(out).n_poses == 120


@pytest.mark.parametrize("command", ["export", "plan", "history"])
def test_derived_files_are_replaced_with_force_only(tmp_path, robotcali_csv, command):
    session = tmp_path / "s.h5"
    assert station("import", robotcali_csv, "--out", session).returncode == 0
    out = tmp_path / "out.csv"
    out.write_text("mine\n")
    args = {"export": ("export", session, "--out", out),
            "plan": ("plan", "--n", "30", "--out", out),
            "history": ("history", "--registry", tmp_path / "h.sqlite", "--export", out)}[command]
    result = station(*args)
    assert_clean_error(result, str(out), "already exists", "derived", "--force")
    assert out.read_text() == "mine\n"
    forced = station(*args, "--force", timeout=600)
    assert forced.returncode == 0, forced.stderr
    assert out.read_text() != "mine\n" and not (tmp_path / "archived").exists()
