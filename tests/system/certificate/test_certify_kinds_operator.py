"""The history never gets a row for a validation or a check session, and the operator of
a session that records none is added at certification, said so, and verified."""

from __future__ import annotations

import json
import sqlite3

import pytest

from station.inputs.kinds import Kind
from tests.cli import station
from tests.kinds import RECORDING


def registry_rows(path) -> list[tuple]:
    if not path.exists():
        return []
    with sqlite3.connect(path) as conn:
        return conn.execute("SELECT * FROM entries ORDER BY id").fetchall()


@pytest.mark.parametrize("kind", [Kind.VALIDATION_SESSION, Kind.CHECK_SESSION])
def test_certify_of_a_measuring_session_adds_no_row(kind, kinds, tmp_path) -> None:
    registry = tmp_path / "registry.sqlite"
    cal = kinds[Kind.CALIBRATION]
    done = station("certify", RECORDING, "--cal", cal, "--cv", "2", "--out", tmp_path / "c1",
                   "--registry", registry)
    assert done.returncode == 1, done.stderr  # INCOMPLETE: recorded
    before = registry_rows(registry)
    assert len(before) == 1
    for args in (["certify", kinds[kind], "--out", tmp_path / "c2"],
                 ["certify", kinds[kind], "--cal", cal, "--cv", "2", "--out", tmp_path / "c3"],
                 ["identify", kinds[kind], "--out", tmp_path / "k.json"]):
        refused = station(*args, "--registry", registry) if args[0] == "certify" \
            else station(*args)
        assert refused.returncode == 2, refused.stderr
        assert f"this is {kind}" in refused.stderr
    assert registry_rows(registry) == before
    assert not (tmp_path / "c2").exists() and not (tmp_path / "k.json").exists()


def test_operator_added_at_certification(kinds, tmp_path) -> None:
    out, registry = tmp_path / "cert", tmp_path / "registry.sqlite"
    done = station("certify", RECORDING, "--cal", kinds[Kind.CALIBRATION], "--cv", "2",
                   "--operator", "W. Tell", "--out", out, "--registry", registry)
    assert done.returncode == 1, done.stderr  # serials still missing: INCOMPLETE
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["identity"]["operator"] == "W. Tell"
    assert cert["identity"]["operator_added_at_certification"] is True
    identity = next(r for r in cert["acceptance"]["rules"] if r["id"] == "identity")
    assert "operator" not in identity["detail"]
    assert "-> enter the serial numbers" in done.stdout  # each open rule says what to do
    assert "-> validate the calibration on fresh poses" in done.stdout
    assert station("verify", out / "certificate.json", RECORDING).returncode == 0


def test_no_operator_says_how_to_add_it(kinds) -> None:
    """The certificate of the kinds fixture was issued without an operator."""
    cert = json.loads(kinds[Kind.CERTIFICATE].read_text())
    identity = next(r for r in cert["acceptance"]["rules"] if r["id"] == "identity")
    from station.certificate.verdict import advice

    assert "operator" in identity["detail"] and "--operator NAME" in advice(identity)


def test_another_operator_than_the_sessions_is_refused(kinds, tmp_path) -> None:
    session = tmp_path / "S.h5"
    imported = station("import", "fixtures/robotcali/robotcali_120.csv", "--out", session,
                       "--operator", "A")
    assert imported.returncode == 0, imported.stderr
    refused = station("certify", session, "--operator", "B", "--out", tmp_path / "c")
    assert refused.returncode == 2 and "records operator 'A'" in refused.stderr
    assert not (tmp_path / "c").exists()
