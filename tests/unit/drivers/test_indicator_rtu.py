"""RTU frames: the client's frame builders and decoder against the golden frames."""

from __future__ import annotations

import json
import random
from pathlib import Path

import pytest

from drivers.indicator import RegisterMap, rtu

GOLDEN = json.loads(
    (Path(__file__).resolve().parents[3] / "fixtures" / "modbus" / "golden_frames.json").read_text()
)


def golden(name: str) -> bytes:
    return bytes.fromhex(GOLDEN[name]["hex"])


def bitwise_crc(data: bytes) -> bytes:
    """CRC-16/MODBUS written out bit by bit (independent of pymodbus' table)."""
    crc = 0xFFFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = (crc >> 1) ^ 0xA001 if crc & 1 else crc >> 1
    return bytes([crc & 0xFF, crc >> 8])


def test_golden_frames_have_valid_crcs() -> None:
    for name, entry in GOLDEN.items():
        if name.startswith("_"):
            continue
        frame = bytes.fromhex(entry["hex"])
        assert bitwise_crc(frame[:-2]) == frame[-2:], name


def test_crc_matches_the_bitwise_algorithm() -> None:
    rng = random.Random(1)
    for _ in range(200):
        data = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 40)))
        assert rtu.crc16(data) == bitwise_crc(data)


def test_any_single_byte_error_breaks_the_crc() -> None:
    frame = golden("reply_float32_big_word")
    for index in range(len(frame)):
        for mask in (0x01, 0x80, 0xFF, 0x5A):
            broken = frame[:index] + bytes([frame[index] ^ mask]) + frame[index + 1 :]
            assert not rtu.crc_ok(broken)


def test_request_builders_produce_the_golden_bytes() -> None:
    assert rtu.read_request(1, 3, 0, 2) == golden("read_holding_request")
    assert rtu.read_request(1, 3, 4000, 2) == golden("read_holding_request_lumel_4000")
    assert rtu.read_request(1, 3, 7000, 2) == golden("read_holding_request_lumel_7000")
    assert rtu.read_request(1, 4, 0, 2) == golden("read_input_request")
    assert rtu.write_register_request(1, 16, 1) == golden("write_zero_request")
    assert rtu.exception_reply(1, 3, 2) == golden("exception_illegal_address")
    assert rtu.exception_reply(1, 3, 6) == golden("exception_device_busy")


@pytest.mark.parametrize("name", ["reply_float32_big_word", "reply_float32_little_word"])
def test_float_replies_decode_to_the_length(name: str) -> None:
    entry = GOLDEN[name]
    reply = rtu.decode_reply(golden(name))
    assert (reply.unit, reply.function, reply.exception_code) == (1, 3, None)
    m = RegisterMap(data_type="float32", word_order=entry["word_order"])
    assert m.decode(reply.registers) == entry["value_mm"]
    assert len(golden(name)) == rtu.reply_length(3, 2)


def test_int16_reply_with_decimal_places() -> None:
    entry = GOLDEN["reply_int16_one_decimal"]
    reply = rtu.decode_reply(golden("reply_int16_one_decimal"))
    m = RegisterMap(data_type="int16")
    assert m.decode_raw(reply.registers) == entry["raw"]
    assert m.decode(reply.registers, decimals=entry["decimals"]) == entry["value_mm"]


def test_exception_reply_decodes_to_its_code() -> None:
    reply = rtu.decode_reply(golden("exception_illegal_address"))
    assert (reply.function, reply.exception_code) == (3, 2)
    assert len(golden("exception_illegal_address")) == rtu.EXCEPTION_REPLY_LENGTH
    assert "illegal data address" in rtu.exception_text(2)
    assert 2 in rtu.PERMANENT_EXCEPTIONS and 6 not in rtu.PERMANENT_EXCEPTIONS


def test_bad_frames_are_rejected_not_decoded() -> None:
    frame = golden("reply_float32_big_word")
    with pytest.raises(rtu.FrameError, match="bad CRC"):
        rtu.decode_reply(frame[:-1] + bytes([frame[-1] ^ 1]))
    with pytest.raises(rtu.FrameError, match="too short"):
        rtu.decode_reply(frame[:3])
