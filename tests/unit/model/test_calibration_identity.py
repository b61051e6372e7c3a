"""A calibration file's identity (issue 24): it reads back exactly, so its digest is the
same however often it is read and written; a file from before digest_version 2 still
verifies as it was computed and is known by both digests."""

from __future__ import annotations

import json

import pytest

from station.errors import StationError
from station.identify.calibrate import Settings, calibrate
from station.model.calibration import read_calibration
from station.model.digest import calibration_digest, sha256_file
from station.session.pose_files import load_poses

FAST = Settings(method="lm", model="cartesian", cv_folds=2)


@pytest.fixture(scope="module")
def written(tmp_path_factory, robotcali_csv):
    path = tmp_path_factory.mktemp("cal") / "cal.json"
    calibrate(load_poses(robotcali_csv), FAST).write(path)
    return path


def test_the_file_reads_back_exactly_and_names_its_data(written, robotcali_csv):
    doc = json.loads(written.read_text())
    again = read_calibration(written)
    assert again.to_json() == doc  # every value, the display sigmas included
    assert again.digest == again.content_digest == doc["digest"]
    assert again.digests == (doc["digest"],) and again.digest_warning == ""
    assert doc["source_sha256"] == sha256_file(robotcali_csv)
    assert doc["provenance"]["source_file"] == str(robotcali_csv)


def test_identifying_again_gives_the_same_digest(written, robotcali_csv):
    again = calibrate(load_poses(robotcali_csv), FAST)
    assert again.content_digest == json.loads(written.read_text())["digest"]


def test_an_old_file_verifies_as_written_and_goes_by_both_names(written, tmp_path):
    doc = json.loads(written.read_text())
    for key in ("digest_version", "sigma_values", "prior_sigma_values", "provenance",
                "source_sha256", "digest"):
        doc.pop(key)
    doc["digest"] = calibration_digest(doc)  # as the station computed it before issue 24
    old = tmp_path / "old.json"
    old.write_text(json.dumps(doc, indent=2))
    cal = read_calibration(old)
    assert cal.digest == doc["digest"] and cal.digest_warning == ""
    assert cal.digests[1] == doc["digest"] and cal.digests[0] == cal.content_digest
    doc["elapsed_s"] += 1.0  # the run time is covered in an old file: an edit
    old.write_text(json.dumps(doc))
    with pytest.raises(StationError, match="does not match its digest"):
        read_calibration(old)
