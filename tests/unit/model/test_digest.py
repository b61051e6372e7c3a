"""station.model.digest: the calibration digest and the same-robot check."""

import hashlib
import json

import pytest

from station.errors import StationError
from station.model.digest import (
    DIGEST_VERSION,
    calibration_digest,
    check_digest,
    check_same_robot,
    digest_matches,
    known_serial,
    require_same_calibration,
    with_digest,
)


def test_digest_is_sha256_of_canonical_json_without_digest_key():
    doc = {"b": 1, "a": [1.5, "x"], "digest": "old"}
    expected = hashlib.sha256(b'{"a":[1.5,"x"],"b":1}').hexdigest()
    assert calibration_digest(doc) == expected
    assert calibration_digest({"a": [1.5, "x"], "b": 1}) == expected  # key order, no digest


def test_digest_changes_with_any_value_and_survives_reindenting():
    doc = with_digest({"robot_serial": "120-1", "values": [0.1, 0.2]})
    assert digest_matches(doc) is True
    reread = json.loads(json.dumps(doc, indent=4))
    assert digest_matches(reread) is True
    reread["values"][1] = 0.2000001
    assert digest_matches(reread) is False
    assert digest_matches({"values": []}) is None


def test_version_2_digest_leaves_out_run_time_station_version_and_provenance():
    doc = {"digest_version": DIGEST_VERSION, "values": [0.1], "source_sha256": "ab" * 32,
           "elapsed_s": 1.5, "station_version": "0.1.0",
           "provenance": {"host": "a", "identified_utc": "2026-12-21T10:00:00Z"}}
    first = calibration_digest(doc)
    later = {**doc, "elapsed_s": 7.25, "station_version": "0.2.0",
             "provenance": {"host": "b", "identified_utc": "2027-01-01T00:00:00Z"}}
    assert calibration_digest(later) == first
    for key, value in (("values", [0.1000001]), ("source_sha256", "cd" * 32),
                       ("settings", {"model": "joints"})):
        assert calibration_digest({**doc, key: value}) != first, key
    # a version 1 file (before issue 24) covers everything but the digest, its run time too
    old = {k: v for k, v in doc.items() if k != "digest_version"}
    assert calibration_digest({**old, "elapsed_s": 7.25}) != calibration_digest(old)
    with pytest.raises(StationError, match="digest_version 3"):
        calibration_digest({**doc, "digest_version": 3})


def test_check_digest_refuses_an_edit_and_warns_without_one():
    doc = with_digest({"digest_version": DIGEST_VERSION, "values": [0.1]})
    assert check_digest(doc, "CAL.json").digest == doc["digest"]
    assert check_digest(doc, "CAL.json").warning == ""
    with pytest.raises(StationError, match=r"CAL.json: .*does not match its digest "
                       + doc["digest"][:12]):
        check_digest({**doc, "values": [0.2]}, "CAL.json")
    bare = {k: v for k, v in doc.items() if k != "digest"}
    found = check_digest(bare, "CAL.json")
    assert not found.stored and found.digest == doc["digest"]
    assert found.warning.startswith("warning: CAL.json has no digest") and "\n" not in found.warning


def test_require_same_calibration_names_both_digests():
    a, b = "a" * 64, "b" * 64
    require_same_calibration(a, (a, "c" * 64), used_what="V.h5 applied calibration",
                             certified_what="the certified one is", advice="x")
    require_same_calibration(("c" * 64, a), a, used_what="u", certified_what="c", advice="x")
    with pytest.raises(StationError) as found:
        require_same_calibration(a, b, used_what="V.h5 applied calibration",
                                 certified_what="the certified one is", advice="validate it")
    assert str(found.value) == ("V.h5 applied calibration aaaaaaaaaaaa, but the certified one "
                                "is bbbbbbbbbbbb; validate it")


def test_check_same_robot_refuses_another_serial():
    with pytest.raises(StationError, match="--other-robot"):
        check_same_robot("120-111", "120-222", target="session")


def test_check_same_robot_with_flag_records_it():
    record = check_same_robot("120-111", "120-222", other_robot=True)
    assert record == {
        "calibration_robot_serial": "120-111",
        "robot_serial": "120-222",
        "same_robot": False,
        "other_robot": True,
    }


@pytest.mark.parametrize("unknown", [None, "", "unknown", "Not given"])
def test_check_same_robot_unknown_serial_passes_but_says_so(unknown):
    assert check_same_robot(unknown, "120-222")["same_robot"] is None
    assert check_same_robot("120-1", unknown)["same_robot"] is None
    assert known_serial(unknown) is None


def test_check_same_robot_same_serial():
    assert check_same_robot(" 120-1 ", "120-1")["same_robot"] is True
