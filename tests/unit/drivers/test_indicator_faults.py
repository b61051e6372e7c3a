"""FaultSpec: the `--faults` mini-language."""

from __future__ import annotations

import pytest

from drivers.indicator import FaultSpec, FaultSpecError


def test_parse_short_keys() -> None:
    spec = FaultSpec.parse("crc=0.1, drop=0.05,exception=0.01,delay=0.2,drop_n=3,code=4")
    assert spec == FaultSpec(crc_probability=0.1, drop_probability=0.05,
                             exception_probability=0.01, delay_s=0.2, drop_count=3,
                             exception_code=4)
    assert spec.any


def test_parse_field_names_and_empty() -> None:
    assert FaultSpec.parse("crc_probability=0.5").crc_probability == 0.5
    assert FaultSpec.parse("") == FaultSpec()
    assert FaultSpec.parse("none") == FaultSpec()
    assert not FaultSpec().any


def test_str_round_trips() -> None:
    spec = FaultSpec(drop_probability=0.25, crc_count=2, delay_s=0.01)
    assert FaultSpec.parse(str(spec)) == spec
    assert str(FaultSpec()) == "none"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("crc=2", "probability"),
        ("bogus=1", "unknown fault 'bogus'"),
        ("crc", "expected key=value"),
        ("drop=lots", "not a number"),
        ("drop_n=1.5", "not a number"),
        ("delay=-1", "must be >= 0"),
    ],
)
def test_parse_errors_are_one_line(text: str, message: str) -> None:
    with pytest.raises(FaultSpecError, match=message) as info:
        FaultSpec.parse(text)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)
