"""The certificate screen finds a certificate of its calibration that `station certify`
(or the TUI before a restart) wrote into the session's certificate folder."""

from __future__ import annotations

import json
import shutil
from types import SimpleNamespace

from station.inputs.kinds import Kind
from station.model.calibration import read_calibration
from station.tui.screens.certificate import find_certificate


def state_of(calibration):
    return SimpleNamespace(certificate=None, calibration=calibration)


def test_a_certificate_of_this_calibration_is_found(kinds):
    folder = kinds[Kind.CERTIFICATE_FOLDER]
    state = state_of(read_calibration(folder / "calibration.json"))
    find_certificate(state, folder)
    cert = json.loads((folder / "certificate.json").read_text())
    assert state.certificate is not None
    assert state.certificate.certificate_id == cert["certificate_id"]
    assert state.certificate.pdf_path == folder / "certificate.pdf"


def test_a_certificate_of_another_calibration_is_left_alone(kinds, tmp_path):
    folder = tmp_path / "S.certificate"
    shutil.copytree(kinds[Kind.CERTIFICATE_FOLDER], folder)
    cert = json.loads((folder / "certificate.json").read_text())
    cert["calibration"]["digest"] = "0" * 64
    (folder / "certificate.json").write_text(json.dumps(cert))
    state = state_of(read_calibration(folder / "calibration.json"))
    find_certificate(state, folder)
    assert state.certificate is None
    find_certificate(state, tmp_path / "none")  # no folder: nothing found, no error
    assert state.certificate is None


def test_a_validation_written_by_the_cli_is_found_after_a_restart(kinds, tmp_path):
    """`station validate --out <session>.validation.json` of the session's calibration: the
    certificate screen takes it (it said "Validation none yet")."""
    from station.tui.screens.certificate import find_validation

    session = tmp_path / "S.h5"
    shutil.copyfile(kinds[Kind.CALIBRATION_SESSION], session)
    cal = tmp_path / "S.calibration.json"
    shutil.copyfile(kinds[Kind.CALIBRATION], cal)
    shutil.copyfile(kinds[Kind.VALIDATION_FIGURES], tmp_path / "S.validation.json")
    shutil.copyfile(kinds[Kind.VALIDATION_SESSION], tmp_path / "S.validation.h5")
    state = SimpleNamespace(validation=None, validation_path=None, session_path=session,
                            calibration_path=cal)
    find_validation(state)
    assert state.validation_path == tmp_path / "S.validation.json"
    assert state.validation["format"] == "station-validation"
