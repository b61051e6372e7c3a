"""The pipeline's certify step picks the validation run of the calibration it certifies."""

from __future__ import annotations

import json

from station.run.certify import validation_session_for


def _files(tmp_path, applied: str, ours: str):
    cal = tmp_path / "S.calibration.json"
    cal.write_text(json.dumps({"digest": ours}))
    v_json, v_h5 = tmp_path / "S.validation.json", tmp_path / "S.validation.h5"
    v_json.write_text(json.dumps({"calibration_digest": applied}))
    v_h5.write_bytes(b"session")
    return cal, v_json, v_h5


def test_the_validation_of_this_calibration_is_taken(tmp_path):
    cal, v_json, v_h5 = _files(tmp_path, "abc", "abc")
    assert validation_session_for(cal, v_json, v_h5) == v_h5


def test_a_validation_of_another_calibration_or_an_unfinished_one_is_not(tmp_path):
    cal, v_json, v_h5 = _files(tmp_path, "abc", "def")
    assert validation_session_for(cal, v_json, v_h5) is None  # re-identified since
    cal, v_json, v_h5 = _files(tmp_path, "abc", "abc")
    v_json.unlink()  # the run stopped before its figures were written
    assert validation_session_for(cal, v_json, v_h5) is None
    assert validation_session_for(None, v_json, v_h5) is None
    v_json.write_text("{not json")
    assert validation_session_for(cal, v_json, v_h5) is None
