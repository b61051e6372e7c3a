"""EgmRobot codec: exact round trip, ABB field numbers on the wire, unusable datagrams."""

from __future__ import annotations

import math
import struct

import pytest

from drivers.abb.egm import egm_pb2
from drivers.abb.egm.codec import N_JOINTS, MalformedMessage, decode_robot, encode_robot

JOINTS = (12.5, -33.25, 47.125, -0.001, 91.0, -179.9)
XYZ = (374.123456789, -0.5, 630.0)


def _varint(n: int) -> bytes:
    out = bytearray()
    while True:
        byte = n & 0x7F
        n >>= 7
        if n:
            out.append(byte | 0x80)
        else:
            out.append(byte)
            return bytes(out)


def _field(number: int, wire_type: int, payload: bytes) -> bytes:
    key = _varint(number << 3 | wire_type)
    if wire_type == 2:
        return key + _varint(len(payload)) + payload
    return key + payload


def _doubles(values, number: int, packed: bool) -> bytes:
    if packed:
        return _field(number, 2, b"".join(struct.pack("<d", v) for v in values))
    return b"".join(_field(number, 1, struct.pack("<d", v)) for v in values)


def _hand_encoded_robot(seq: int, packed: bool) -> bytes:
    """An EgmRobot built byte by byte from ABB's field numbers, without the generated code."""
    header = _field(1, 0, _varint(seq)) + _field(2, 0, _varint(1234)) + _field(3, 0, _varint(2))
    joints = _doubles(JOINTS, 1, packed)
    pos = b"".join(_field(i + 1, 1, struct.pack("<d", v)) for i, v in enumerate(XYZ))
    quat = b"".join(_field(i + 1, 1, struct.pack("<d", v)) for i, v in enumerate((1, 0, 0, 0)))
    pose = _field(1, 2, pos) + _field(2, 2, quat)
    clock = _field(1, 0, _varint(1_700_000_000)) + _field(2, 0, _varint(250_000))
    feedback = _field(1, 2, joints) + _field(2, 2, pose) + _field(4, 2, clock)
    motor_on = _field(4, 2, _field(1, 0, _varint(1)))
    return _field(1, 2, header) + _field(2, 2, feedback) + motor_on


def test_round_trip_is_exact():
    data = encode_robot(41, JOINTS, XYZ, tm_ms=99, clock_s=1_700_000_000.125)
    fb = decode_robot(data)
    assert fb.seq == 41
    assert fb.joints_deg == JOINTS
    assert fb.cartesian_mm == XYZ
    assert fb.robot_time_s == pytest.approx(1_700_000_000.125, abs=1e-6)


def test_optional_parts_absent():
    fb = decode_robot(encode_robot(7, JOINTS))
    assert fb.cartesian_mm is None
    assert fb.robot_time_s is None


def test_seq_and_tm_reduced_modulo_2_32():
    msg = egm_pb2.EgmRobot.FromString(encode_robot(2**32 + 5, JOINTS, tm_ms=2**32 + 9))
    assert msg.header.seqno == 5
    assert msg.header.tm == 9
    assert msg.header.mtype == egm_pb2.EgmHeader.MSGTYPE_DATA


@pytest.mark.parametrize("packed", [False, True])
def test_decodes_hand_encoded_wire_bytes(packed):
    fb = decode_robot(_hand_encoded_robot(4_000_000_000, packed))
    assert fb.seq == 4_000_000_000
    assert fb.joints_deg == JOINTS
    assert fb.cartesian_mm == XYZ
    assert fb.robot_time_s == pytest.approx(1_700_000_000.25)


def test_field_numbers_are_abbs():
    def numbers(message) -> dict[str, int]:
        return {f.name: f.number for f in message.DESCRIPTOR.fields}

    assert numbers(egm_pb2.EgmHeader) == {"seqno": 1, "tm": 2, "mtype": 3}
    assert numbers(egm_pb2.EgmRobot) == {
        "header": 1, "feedBack": 2, "planned": 3, "motorState": 4, "mciState": 5,
        "mciConvergenceMet": 6, "testSignals": 7, "rapidExecState": 8, "measuredForce": 9,
        "utilizationRate": 10, "moveIndex": 11, "CollisionInfo": 12, "RAPIDfromRobot": 13,
    }  # fmt: skip
    assert numbers(egm_pb2.EgmFeedBack) == {
        "joints": 1, "cartesian": 2, "externalJoints": 3, "time": 4,
    }  # fmt: skip
    assert numbers(egm_pb2.EgmPose) == {"pos": 1, "orient": 2, "euler": 3}
    assert numbers(egm_pb2.EgmClock) == {"sec": 1, "usec": 2}
    assert numbers(egm_pb2.EgmQuaternion) == {"u0": 1, "u1": 2, "u2": 3, "u3": 4}
    assert numbers(egm_pb2.EgmSensor) == {
        "header": 1, "planned": 2, "speedRef": 3, "RAPIDtoRobot": 4,
    }  # fmt: skip


def _robot(**kwargs) -> bytes:
    return egm_pb2.EgmRobot(**kwargs).SerializePartialToString()


@pytest.mark.parametrize(
    ("data", "reason"),
    [
        (b"", "header.seqno"),
        (b"\xff\xff\xff\xff", "not an EgmRobot"),
        (b"hello, robot", "not an EgmRobot"),
        (_robot(header={"seqno": 1}), "feedBack.joints"),
        (_robot(feedBack={"joints": {"joints": JOINTS}}), "header.seqno"),
        (_robot(header={"seqno": 1}, feedBack={"joints": {"joints": JOINTS[:5]}}), "5 values"),
        (
            _robot(header={"seqno": 1}, feedBack={"joints": {"joints": (*JOINTS[:5], math.nan)}}),
            "non-finite",
        ),
        (
            _robot(
                header={"seqno": 1},
                feedBack={"joints": {"joints": JOINTS}, "cartesian": {"pos": {"x": 1.0}}},
            ),
            "required fields",
        ),
        (
            _robot(header={"seqno": 1, "mtype": 3}, feedBack={"joints": {"joints": JOINTS}}),
            "MSGTYPE_CORRECTION",
        ),
    ],
)
def test_unusable_datagrams_are_rejected_with_a_reason(data, reason):
    with pytest.raises(MalformedMessage) as info:
        decode_robot(data)
    assert reason in str(info.value)
    assert "\n" not in str(info.value)


def test_joint_count_constant():
    assert N_JOINTS == 6
