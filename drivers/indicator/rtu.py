"""Modbus RTU frames for the indicator, built and checked with pymodbus' PDUs and RTU framer.

Pure functions on bytes (no I/O), so the golden-frame tests and the client share them. The
client knows exactly which reply it waits for, so it reads a fixed number of bytes instead
of guessing frame ends from line silence: `reply_length()` gives that number.
"""

from __future__ import annotations

from dataclasses import dataclass

from pymodbus.framer import FramerRTU
from pymodbus.pdu import DecodePDU, ExceptionResponse, ModbusPDU
from pymodbus.pdu.register_message import (
    ReadHoldingRegistersRequest,
    ReadHoldingRegistersResponse,
    ReadInputRegistersRequest,
    ReadInputRegistersResponse,
    WriteSingleRegisterRequest,
)

EXCEPTION_NAMES = {
    1: "illegal function",
    2: "illegal data address",
    3: "illegal data value",
    4: "device failure",
    5: "acknowledge",
    6: "device busy",
    8: "memory parity error",
    10: "gateway path unavailable",
    11: "gateway target failed to respond",
}
# Exception codes that say the request itself is wrong: retrying the same frame cannot help.
PERMANENT_EXCEPTIONS = frozenset({1, 2, 3})

_REQUESTS = {3: ReadHoldingRegistersRequest, 4: ReadInputRegistersRequest}
_RESPONSES = {3: ReadHoldingRegistersResponse, 4: ReadInputRegistersResponse}
_client_framer = FramerRTU(DecodePDU(is_server=False))


def crc16(data: bytes) -> bytes:
    """Modbus CRC-16 of `data`, as the two bytes sent on the wire (low byte first)."""
    return FramerRTU.compute_CRC(data).to_bytes(2, "big")


def crc_ok(frame: bytes) -> bool:
    """Whether the frame's last two bytes are the CRC of the rest."""
    return len(frame) >= 4 and crc16(frame[:-2]) == frame[-2:]


def read_request(unit: int, function: int, address: int, count: int) -> bytes:
    """Frame of a read holding (03) / input (04) registers request."""
    pdu = _REQUESTS[function](address=address, count=count, dev_id=unit)
    return _client_framer.buildFrame(pdu)


def read_reply(unit: int, function: int, registers: list[int]) -> bytes:
    """Frame of a read holding (03) / input (04) registers reply holding `registers`."""
    pdu = _RESPONSES[function](registers=list(registers), dev_id=unit)
    return _client_framer.buildFrame(pdu)


def write_register_request(unit: int, address: int, value: int) -> bytes:
    """Frame of a write single register (06) request."""
    pdu = WriteSingleRegisterRequest(address=address, registers=[value], dev_id=unit)
    return _client_framer.buildFrame(pdu)


def reply_length(function: int, count: int = 0) -> int:
    """Bytes of a normal reply: reads 5 + 2*count, write single register 8."""
    if function in _REQUESTS:
        return 5 + 2 * count
    if function == 6:
        return 8
    raise ValueError(f"no reply length for function {function}")


EXCEPTION_REPLY_LENGTH = 5


def exception_reply(unit: int, function: int, code: int) -> bytes:
    """Frame of an exception reply (function | 0x80, exception code)."""
    frame = bytes([unit, function | 0x80, code])
    return frame + crc16(frame)


@dataclass(frozen=True)
class Reply:
    """A reply frame that passed the CRC check, decoded by pymodbus."""

    unit: int
    function: int
    pdu: ModbusPDU

    @property
    def exception_code(self) -> int | None:
        return self.pdu.exception_code if isinstance(self.pdu, ExceptionResponse) else None

    @property
    def registers(self) -> list[int]:
        return list(self.pdu.registers)


class FrameError(ValueError):
    """The bytes are not a valid reply frame (bad CRC, truncated, undecodable)."""


def decode_reply(frame: bytes) -> Reply:
    """Check the CRC and decode one complete reply frame."""
    if len(frame) < 4:
        raise FrameError(f"reply of {len(frame)} bytes is too short")
    if not crc_ok(frame):
        raise FrameError("bad CRC")
    pdu = _client_framer.decoder.decode(frame[1:-2])
    if pdu is None:
        raise FrameError(f"undecodable reply (function {frame[1]:#04x})")
    return Reply(unit=frame[0], function=frame[1] & 0x7F, pdu=pdu)


# Modbus over serial line V1.02 section 2.5.1.1: an RTU frame is unit, function, data, CRC-16.
# Its size follows from the function code and, where the data has one, its byte count.
_FIXED_REQUEST_SIZE = {1: 8, 2: 8, 3: 8, 4: 8, 5: 8, 6: 8}  # address + count/value: 4 bytes
_BYTE_COUNT_REQUEST_AT = {15: 6, 16: 6}  # address, count, byte count, values
_FIXED_REPLY_SIZE = {5: 8, 6: 8, 15: 8, 16: 8}  # echo of address + value/count
_BYTE_COUNT_REPLY_AT = {1: 2, 2: 2, 3: 2, 4: 2}  # byte count, values


def frame_size(buffer: bytes, *, request: bool) -> int | None:
    """Bytes of the RTU frame that starts `buffer`: 0 while too few bytes tell, None if unknown.

    `request` says which way the frame travels (client to device, or the device's reply);
    an exception reply (function | 0x80) is 5 bytes. None means the function code has no size
    rule here, so the caller cannot find the frame's end.
    """
    if len(buffer) < 2:
        return 0
    function = buffer[1]
    if function & 0x80:
        return None if request else EXCEPTION_REPLY_LENGTH
    fixed = _FIXED_REQUEST_SIZE if request else _FIXED_REPLY_SIZE
    counted = _BYTE_COUNT_REQUEST_AT if request else _BYTE_COUNT_REPLY_AT
    if function in fixed:
        return fixed[function]
    if function in counted:
        at = counted[function]
        return at + 1 + buffer[at] + 2 if len(buffer) > at else 0
    return None


def exception_text(code: int) -> str:
    """Human name of a Modbus exception code."""
    return f"exception {code:#04x} ({EXCEPTION_NAMES.get(code, 'unknown')})"


def hexstr(data: bytes) -> str:
    """Bytes as 'AA BB CC' (for logs and golden files)."""
    return data.hex(" ").upper()
