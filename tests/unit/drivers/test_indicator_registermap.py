"""RegisterMap: value encoding per data type and word order, TOML loading, validation."""

from __future__ import annotations

import struct
from pathlib import Path

import pytest

from drivers.errors import DeviceError
from drivers.indicator import GENERIC_FLOAT32, RegisterMap, RegisterMapError

MAPS = Path(__file__).resolve().parents[3] / "fixtures" / "indicators"


def test_float32_word_orders_put_the_ieee_words_where_the_manuals_say() -> None:
    # 1234.5 = 0x449A5000 (B3 B2 B1 B0 = 44 9A 50 00)
    big = RegisterMap(data_type="float32", word_order="big")
    little = RegisterMap(data_type="float32", word_order="little")
    swapped_bytes = RegisterMap(data_type="float32", word_order="big", byte_order="little")
    assert big.encode(1234.5) == [0x449A, 0x5000]
    assert little.encode(1234.5) == [0x5000, 0x449A]  # Lumel "B1 B0 B3 B2"
    assert swapped_bytes.encode(1234.5) == [0x9A44, 0x0050]
    for m in (big, little, swapped_bytes):
        assert m.decode(m.encode(1234.5)) == 1234.5


@pytest.mark.parametrize("data_type", ["float32", "int32", "uint32", "int16", "uint16"])
@pytest.mark.parametrize("word_order", ["big", "little"])
@pytest.mark.parametrize("byte_order", ["big", "little"])
def test_encode_decode_round_trip(data_type: str, word_order: str, byte_order: str) -> None:
    m = RegisterMap(data_type=data_type, word_order=word_order, byte_order=byte_order, scale=0.01)
    for length_mm in (0.0, 12.34, 300.0, 327.67):
        registers = m.encode(length_mm)
        assert len(registers) == m.register_count
        assert all(0 <= r <= 0xFFFF for r in registers)
        assert m.decode(registers) == pytest.approx(length_mm, abs=1e-4)


def test_int32_raw_values_match_struct_packing() -> None:
    m = RegisterMap(data_type="int32", scale=0.001)  # counts of 1 um
    registers = m.encode(-1234.567)
    raw = struct.unpack(">i", struct.pack(">HH", *registers))[0]
    assert raw == -1234567
    assert m.decode(registers) == pytest.approx(-1234.567)


def test_signed_int16_and_decimals() -> None:
    m = RegisterMap(data_type="int16", decimal_register=30, decimal_map=(3, 2, 1, 0))
    assert m.decimals_from_register(0) == 3  # NOVUS DP.PO 0 -> X.XXX
    assert m.decimals_from_register(3) == 0
    assert m.decimal_register_value(1) == 2
    assert m.decode([12345], decimals=1) == 1234.5
    assert m.decode([0xFFFF]) == -1.0
    assert m.encode(-1.0) == [0xFFFF]


def test_integer_encoding_rounds_and_clamps() -> None:
    m = RegisterMap(data_type="int16")
    assert m.encode(12.6) == [13]
    assert m.encode(1e9) == [0x7FFF]
    assert m.encode(-1e9) == [0x8000]
    assert RegisterMap(data_type="uint16").encode(-5) == [0]


def test_scale_and_offset() -> None:
    m = RegisterMap(data_type="int32", scale=0.01, offset_mm=100.0)
    assert m.decode(m.encode(250.0)) == pytest.approx(250.0)
    assert m.decode([0, 1000]) == pytest.approx(110.0)


def test_decimal_register_without_map_means_places() -> None:
    m = RegisterMap(data_type="int16", decimal_register=5)
    assert m.decimals_from_register(2) == 2
    with pytest.raises(RegisterMapError, match="expected 0..9"):
        m.decimals_from_register(12)


@pytest.mark.parametrize("name", ["generic-float32", "lumel-n31u", "novus-n1540"])
def test_shipped_maps_load(name: str) -> None:
    m = RegisterMap.from_toml(MAPS / f"{name}.toml")
    assert m.name == name
    assert m.function in (3, 4)
    assert RegisterMap.from_dict(m.to_dict(), default_name=name) == m


def test_generic_toml_matches_the_builtin_constant() -> None:
    assert RegisterMap.from_toml(MAPS / "generic-float32.toml") == GENERIC_FLOAT32


def test_lumel_and_novus_maps_say_what_their_manuals_say() -> None:
    lumel = RegisterMap.from_toml(MAPS / "lumel-n31u.toml")
    assert (lumel.register, lumel.word_order, lumel.stopbits) == (7000, "little", 2)
    novus = RegisterMap.from_toml(MAPS / "novus-n1540.toml")
    assert (novus.data_type, novus.decimal_register) == ("int16", 30)
    assert novus.decimal_map == (3, 2, 1, 0)


def test_every_shipped_map_says_where_its_defaults_come_from() -> None:
    for path in MAPS.glob("*.toml"):
        text = path.read_text()
        assert text.lstrip().startswith("#"), path
        if path.stem != "generic-float32":
            assert "Documented" in text and "Assumption" in text, path


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"function": 6}, "function=6"),
        ({"parity": "X"}, "parity='X'"),
        ({"unit": 0}, "unit=0"),
        ({"register": 70000}, "register=70000"),
        ({"data_type": "float64"}, "format='float64'"),
        ({"word_order": "middle"}, "word_order='middle'"),
        ({"scale": 0.0}, "scale=0.0"),
        ({"decimal_map": (1, 0)}, "needs a decimal_register"),
        ({"stopbits": 3}, "stopbits=3"),
        ({"baudrate": -9600}, "baudrate=-9600"),
    ],
)
def test_validation_names_the_field(changes: dict, message: str) -> None:
    with pytest.raises(RegisterMapError, match=message.replace("(", r"\(")) as info:
        GENERIC_FLOAT32.replace(**changes)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, DeviceError)  # the CLI turns it into one line, exit 2


def test_toml_errors_are_one_line_with_the_path(tmp_path: Path) -> None:
    bad_key = tmp_path / "bad.toml"
    bad_key.write_text('[modbus]\nunit = 1\nregsiter = 3\n')
    with pytest.raises(RegisterMapError, match=r"bad.toml: unknown key 'regsiter' in \[modbus\]"):
        RegisterMap.from_toml(bad_key)
    bad_section = tmp_path / "section.toml"
    bad_section.write_text("[modbuss]\nunit = 1\n")
    with pytest.raises(RegisterMapError, match=r"unknown section \[modbuss\]"):
        RegisterMap.from_toml(bad_section)
    not_toml = tmp_path / "broken.toml"
    not_toml.write_text("[serial\n")
    with pytest.raises(RegisterMapError, match="not valid TOML"):
        RegisterMap.from_toml(not_toml)
    wrong_type = tmp_path / "type.toml"
    wrong_type.write_text('[modbus]\nunit = "one"\n')
    with pytest.raises(RegisterMapError, match="unit='one'"):
        RegisterMap.from_toml(wrong_type)
    with pytest.raises(RegisterMapError, match="cannot read register map"):
        RegisterMap.from_toml(tmp_path / "missing.toml")


def test_map_is_frozen() -> None:
    with pytest.raises(AttributeError):
        GENERIC_FLOAT32.register = 5  # type: ignore[misc]


def test_only_the_zero_register_is_writable() -> None:
    """The value and the decimal point are measurements: a write to them is refused
    (the fake answers exception 02, Modbus Application Protocol V1.1b3, 6.6)."""
    m = GENERIC_FLOAT32.replace(decimal_register=20)
    assert m.writable(16)
    assert not m.writable(0) and not m.writable(1) and not m.writable(20)
    assert not m.writable(15, 2) and not m.writable(16, 2)
    assert not GENERIC_FLOAT32.replace(zero_register=None).writable(16)
