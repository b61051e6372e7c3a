"""Issue 24: a calibration's digest does not change with the clock, a certificate's id
derives from its content, a certificate is never silently replaced (--force archives it
and the history knows where), and a validation of another calibration is refused naming
both digests. Real files through the CLI; the sessions are the recorded virtual cell and
the RobotCali poses written as a rich session."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

from station.model.digest import sha256_file
from station.registry import Registry, resolve
from tests.cli import ROOT, assert_clean_error, station
from tests.system.certificate.test_certificate_cli import write_rich_session

pytestmark = pytest.mark.system

FAST = ("--method", "slm", "--cv", "2")
SIM_SESSION = ROOT / "recordings" / "sim_irb120_seed0.h5"
ID = re.compile(r"certificate (SC-\d{8}-[0-9A-F]{10}): (PASS|FAIL|INCOMPLETE)")


@pytest.fixture(scope="module")
def work(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("records")


@pytest.fixture(scope="module")
def rich(work, robotcali_csv) -> Path:
    path = work / "rich.h5"
    write_rich_session(robotcali_csv, path)
    return path


def digest(path: Path) -> str:
    return json.loads(Path(path).read_text())["digest"]


def certified(result) -> str:
    found = ID.search(result.stdout)
    assert found, (result.returncode, result.stdout, result.stderr)
    return found.group(1)


def test_identify_twice_and_certify_name_one_calibration(work, rich):
    """The digest covers what the calibration is, not how long the fit took: identify
    twice gives one digest, and certify, which identifies again, certifies that digest."""
    a, b = work / "a.json", work / "b.json"
    for out in (a, b):
        result = station("identify", rich, *FAST, "--out", out)
        assert result.returncode == 0, result.stderr
    doc = json.loads(a.read_text())
    assert doc["digest_version"] == 2 and doc["source_sha256"] == sha256_file(rich)
    assert set(doc["provenance"]) == {"host", "identified_utc", "source_file"}
    assert digest(a) == digest(b)
    out = work / "cert"
    result = station("certify", rich, *FAST, "--out", out, "--registry", work / "reg.sqlite")
    assert result.returncode == 1, result.stderr  # no validation: INCOMPLETE
    assert digest(out / "calibration.json") == digest(a)
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["calibration"]["digest"] == digest(a)


def test_certify_twice_refuses_then_force_archives_and_the_history_follows(work, rich):
    registry = work / "twice.sqlite"
    out = work / "twice"
    first = station("certify", rich, *FAST, "--out", out, "--registry", registry)
    assert first.returncode == 1, first.stderr
    first_id = certified(first)
    hashes = {name: sha256_file(out / name)
              for name in ("certificate.json", "certificate.pdf", "calibration.json")}
    # the same settings: the same certificate, refused before the identification
    again = station("certify", rich, *FAST, "--out", out, "--registry", registry)
    assert_clean_error(again, str(out), f"already holds certificate {first_id}", "--force")
    assert {n: sha256_file(out / n) for n in hashes} == hashes
    forced = station("certify", rich, *FAST, "--out", out, "--registry", registry, "--force")
    assert forced.returncode == 1, forced.stderr
    assert certified(forced) == first_id  # the same content on the same day: the same id
    line = next(x for x in forced.stdout.splitlines() if x.startswith("archived"))
    assert f"archived the old certificate {first_id} to {out / 'archived'}" in line
    archived = Path(line.rsplit(" to ", 1)[1].rstrip("/"))
    assert {n: sha256_file(archived / n) for n in hashes} == hashes
    with Registry.open(resolve(str(registry))) as reg:
        old, new = reg.entry(1), reg.entry(2)
    for f in old["files"]:
        assert sha256_file(f["path"]) == f["sha256"], f  # where the old files are now
    moved = {f["name"]: f for f in old["files"] if "recorded_path" in f}
    assert set(moved) == set(hashes)
    assert moved["certificate.json"]["recorded_path"] == str(out / "certificate.json")
    assert all(sha256_file(f["path"]) == f["sha256"] for f in new["files"])


def test_other_settings_give_another_calibration_and_another_id(work, rich):
    registry = work / "other.sqlite"
    a = station("certify", rich, *FAST, "--out", work / "slm", "--registry", registry)
    b = station("certify", rich, "--method", "lm", "--cv", "2", "--out", work / "lm",
                "--registry", registry)
    assert a.returncode == 1 and b.returncode == 1, (a.stderr, b.stderr)
    assert certified(a) != certified(b)
    assert digest(work / "slm" / "calibration.json") != digest(work / "lm" / "calibration.json")


@pytest.fixture(scope="module")
def validated(work) -> tuple[Path, Path, Path]:
    """The recorded virtual-cell session, its calibration (slm, 2 folds) and a validation
    session of that calibration on 3 fresh poses of the virtual cell."""
    session = work / "sim.h5"
    session.write_bytes(SIM_SESSION.read_bytes())
    cal = work / "sim-cal.json"
    result = station("identify", session, *FAST, "--out", cal)
    assert result.returncode == 0, result.stderr
    result = station("validate", cal, "--sim", "--n", "3", "--time-scale", "0.01",
                     "--out", work / "V.json", timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    return session, cal, work / "V.h5"


def test_validation_of_another_calibration_is_refused_naming_both(work, validated):
    session, cal, validation = validated
    out = work / "other-cal"
    result = station("certify", session, "--method", "lm", "--cv", "2", "--validation",
                     validation, "--out", out, "--registry", work / "val.sqlite")
    applied = json.loads((work / "V.json").read_text())["calibration_digest"]
    assert_clean_error(result, str(validation), applied[:12], "the calibration certified is")
    assert not (out / "certificate.json").exists()


def test_incomplete_and_validated_certificates_of_one_session_have_two_ids(work, validated):
    """Issue 24's case 3: the certificate without and with the validation of its
    calibration say different things, so their ids differ."""
    session, cal, validation = validated
    registry = work / "ids.sqlite"
    plain = station("certify", session, *FAST, "--out", work / "plain", "--registry", registry)
    with_validation = station("certify", session, *FAST, "--validation", validation,
                              "--out", work / "validated", "--registry", registry)
    assert plain.returncode == 1 and with_validation.returncode == 1, with_validation.stderr
    assert certified(plain) != certified(with_validation)
    doc = json.loads((work / "validated" / "certificate.json").read_text())
    assert doc["validation"]["calibration_digest"] == digest(cal) == doc["calibration"]["digest"]
