"""station.model.digest: the calibration digest and the same-robot check."""

import hashlib
import json

import pytest

from station.errors import StationError
from station.model.digest import (
    calibration_digest,
    check_same_robot,
    digest_matches,
    known_serial,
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
