"""The bytes on the pty are exactly the golden Modbus RTU frames (sniffed at the fake's relay)."""

from __future__ import annotations

import contextlib
import json
from pathlib import Path

import pytest

from drivers.errors import ProtocolError
from drivers.indicator import (
    GENERIC_FLOAT32,
    FakeIndicator,
    FaultSpec,
    IndicatorClient,
    RegisterMap,
)

pytestmark = [pytest.mark.system, pytest.mark.timeout(30)]

ROOT = Path(__file__).resolve().parents[3]
GOLDEN = json.loads((ROOT / "fixtures" / "modbus" / "golden_frames.json").read_text())
FAST = {"timeout_s": 0.2, "retries": 0}


def golden(name: str) -> bytes:
    return bytes.fromhex(GOLDEN[name]["hex"])


def exchange(register_map: RegisterMap, value_mm: float, action, *, decimals: int = 0,
             faults: FaultSpec | None = None,
             client_map: RegisterMap | None = None) -> list[tuple[str, bytes]]:
    """Run `action(client)` against a recording fake; return the wire after connect()."""
    with FakeIndicator(lambda: value_mm, register_map, faults, decimals=decimals,
                       record_wire=64) as fake, \
            IndicatorClient(fake.device_path, client_map or register_map, **FAST) as client:
        fake.wire.clear()  # drop the decimal-point read done by connect()
        with contextlib.suppress(ProtocolError):
            action(client)
        return list(fake.wire)


def test_float32_read_high_word_first() -> None:
    wire = exchange(GENERIC_FLOAT32, 1234.5, lambda c: c.read_length_mm())
    assert wire == [("request", golden("read_holding_request")),
                    ("reply", golden("reply_float32_big_word"))]


def test_float32_read_low_word_first() -> None:
    little = GENERIC_FLOAT32.replace(word_order="little")
    wire = exchange(little, 1234.5, lambda c: c.read_length_mm())
    assert wire == [("request", golden("read_holding_request")),
                    ("reply", golden("reply_float32_little_word"))]


def test_input_register_read_request() -> None:
    wire = exchange(GENERIC_FLOAT32.replace(function=4), 1.0, lambda c: c.read_length_mm())
    assert wire[0] == ("request", golden("read_input_request"))


def test_lumel_map_reads_7000() -> None:
    lumel = RegisterMap.from_toml(ROOT / "fixtures" / "indicators" / "lumel-n31u.toml")
    values: list[float] = []
    wire = exchange(lumel, 1234.5, lambda c: values.append(c.read_length_mm()))
    assert wire[0] == ("request", golden("read_holding_request_lumel_7000"))
    assert wire[1] == ("reply", golden("reply_float32_little_word"))
    assert values == [1234.5]


def test_novus_int16_with_one_decimal() -> None:
    novus = RegisterMap.from_toml(ROOT / "fixtures" / "indicators" / "novus-n1540.toml")
    values: list[float] = []
    wire = exchange(novus, 1234.5, lambda c: values.append(c.read_length_mm()), decimals=1)
    assert wire[1] == ("reply", golden("reply_int16_one_decimal"))
    assert values == [1234.5]


def test_illegal_address_exception_from_pymodbus() -> None:
    wire = exchange(GENERIC_FLOAT32, 1.0, lambda c: c.read_length_mm(),
                    client_map=GENERIC_FLOAT32.replace(register=100))
    assert wire[1] == ("reply", golden("exception_illegal_address"))


def test_injected_busy_exception() -> None:
    wire = exchange(GENERIC_FLOAT32, 1.0, lambda c: c.read_length_mm(),
                    faults=FaultSpec(exception_count=1))
    assert wire == [("request", golden("read_holding_request")),
                    ("reply", golden("exception_device_busy"))]


def test_zero_command_and_its_echo() -> None:
    wire = exchange(GENERIC_FLOAT32, 1.0, lambda c: c.zero())
    assert wire == [("request", golden("write_zero_request")),
                    ("reply", golden("write_zero_request"))]
