"""RAPID literal text (num, string, jointtarget) as RWS carries it, and the StationMove names."""

from __future__ import annotations

import re

import pytest

from drivers.abb import rapid
from drivers.abb.rws import rapid_values as rv


@pytest.mark.parametrize(
    ("value", "text"),
    [(0, "0"), (3.0, "3"), (-12, "-12"), (0.5, "0.5"), (1e-7, "1e-07"), (123.456789, "123.456789")],
)
def test_format_num(value: float, text: str) -> None:
    assert rv.format_num(value) == text
    assert rv.parse_num(text) == pytest.approx(value)


@pytest.mark.parametrize("bad", ["", "abc", "1,5", "[1]", "nan"])
def test_parse_num_rejects_non_numbers(bad: str) -> None:
    with pytest.raises(ValueError, match="not a RAPID num"):
        rv.parse_num(bad)


def test_format_num_rejects_non_finite() -> None:
    with pytest.raises(ValueError, match="finite"):
        rv.format_num(float("inf"))


@pytest.mark.parametrize("value", ["", "plain", 'say "hi"', "back\\slash", "axis 3 target 80 deg"])
def test_string_round_trip(value: str) -> None:
    text = rv.format_string(value)
    assert text.startswith('"') and text.endswith('"')
    assert rv.parse_string(text) == value


def test_string_quotes_are_doubled_as_rapid_wants() -> None:
    assert rv.format_string('a"b') == '"a""b"'


def test_jointtarget_literal_has_unused_external_axes() -> None:
    text = rv.format_jointtarget([10, -20.5, 30.25, 0, 90, -180])
    assert text == "[[10,-20.5,30.25,0,90,-180],[9E+09,9E+09,9E+09,9E+09,9E+09,9E+09]]"


def test_jointtarget_round_trip_keeps_four_decimals() -> None:
    joints = (1.23456, -0.00004, 45.0, -90.12344, 0.5, 359.99999)
    parsed = rv.parse_jointtarget(rv.format_jointtarget(joints))
    assert parsed == pytest.approx(joints, abs=5e-5)


def test_parse_jointtarget_as_the_controller_writes_it() -> None:
    text = "[[0.5, -1E+01, 3, 4, 5, 6], [9E+09, 9E+09, 9E+09, 9E+09, 9E+09, 9E+09]]"
    assert rv.parse_jointtarget(text) == (0.5, -10.0, 3.0, 4.0, 5.0, 6.0)


@pytest.mark.parametrize(
    "bad", ["[1,2,3,4,5,6]", "[[1,2,3,4,5],[9E9,9E9,9E9,9E9,9E9,9E9]]", "[[a,2,3,4,5,6],[0]]"]
)
def test_parse_jointtarget_rejects_malformed(bad: str) -> None:
    with pytest.raises(ValueError):
        rv.parse_jointtarget(bad)


def test_format_jointtarget_needs_six_finite_axes() -> None:
    with pytest.raises(ValueError, match="6 robot axes"):
        rv.format_jointtarget([1, 2, 3])
    with pytest.raises(ValueError, match="finite"):
        rv.format_jointtarget([0, 0, float("nan"), 0, 0, 0])


def test_next_seq_wraps_to_one() -> None:
    assert rapid.next_seq(0) == 1
    assert rapid.next_seq(41) == 42
    assert rapid.next_seq(rapid.SEQ_MAX) == 1


def test_module_file_declares_the_handshake_data() -> None:
    """The names and types Python uses are the ones StationMove.mod declares."""
    text = rapid.MODULE_FILE.read_text(encoding="utf-8")
    assert re.search(rf"^MODULE {rapid.MODULE}\b", text, re.MULTILINE)
    for name, (dattyp, initial) in rapid.DECLARATIONS.items():
        match = re.search(rf"PERS {dattyp} {name} := (.*);", text)
        assert match, f"{name} ({dattyp}) not declared PERS in {rapid.MODULE_FILE.name}"
        assert match.group(1) == initial
    for name, value in (("SM_IDLE", 0), ("SM_MOVING", 1), ("SM_ERROR", 2)):
        assert re.search(rf"CONST num {name} := {value};", text)
    assert (rapid.STATUS_IDLE, rapid.STATUS_MOVING, rapid.STATUS_ERROR) == (0, 1, 2)
    assert "MoveAbsJ target, sm_speed, fine, tool0;" in text


def test_axis_limits_and_check_target_follow_the_module() -> None:
    low, high = rapid.axis_limits_deg()
    assert low == (-165.0, -110.0, -110.0, -160.0, -120.0, -400.0)
    assert high == (165.0, 110.0, 70.0, 160.0, 120.0, 400.0)
    assert rapid.check_target([0, 0, 0, 0, 30, 0]) == ""
    assert rapid.check_target([0, 0, 80, 0, 0, 0]) == "axis 3 target 80 deg outside limits"
    assert rapid.check_target([-170.5, 0, 0, 0, 0, 0]).startswith("axis 1 target -170.5")
