"""Pure parts of the session store: lookup3, CRCs, record validation, flags."""

from __future__ import annotations

import numpy as np
import pytest

from station.errors import StationError
from station.session import PoseFlag, PoseRecord
from station.session.record import to_rows
from station.session.schema import POSE_COLUMNS, RAW_COLUMNS, pose_crc
from station.session.superblock import lookup3
from station.session.writer import _encode, _identity_attributes


def test_lookup3_matches_the_reference_vectors() -> None:
    # Test values from Bob Jenkins' lookup3.c driver5().
    assert lookup3(b"") == 0xDEADBEEF
    assert lookup3(b"", 0xDEADBEEF) == 0xBD5B7DDE
    assert lookup3(b"Four score and seven years ago") == 0x17770551
    assert lookup3(b"Four score and seven years ago", 1) == 0xCD628161


def _record(**overrides) -> PoseRecord:
    values = dict(
        plan_index=3,
        t_start_s=1.7e9,
        t_end_s=1.7e9 + 1.0,
        joints_deg=np.arange(6.0),
        joints_spread_deg=np.full(6, 0.01),
        cartesian_mm=np.array([1.0, 2.0, 3.0]),
        cartesian_spread_mm=np.zeros(3),
        length_mm=500.0,
        length_spread_mm=0.02,
        n_samples=4,
        flags=int(PoseFlag.RETRIED),
        raw_time_s=np.arange(4.0),
        raw_length_mm=np.full(4, 500.0),
        raw_joints_deg=None,
    )
    values.update(overrides)
    return PoseRecord(**values)


def test_to_rows_gives_every_column_with_its_stored_type() -> None:
    row, raw = to_rows(_record(), pose_row=7, raw_start=100, where="s.h5")
    assert set(row) == {name for name, *_ in POSE_COLUMNS} - {"crc32"}
    assert set(raw) == {name for name, *_ in RAW_COLUMNS}
    assert row["raw_start"] == 100 and row["raw_count"] == 4
    assert np.all(raw["pose_row"] == 7)
    assert raw["joints_deg"].shape == (4, 6) and np.all(np.isnan(raw["joints_deg"]))
    none_cart, _ = to_rows(_record(cartesian_mm=None), 0, 0, "s.h5")
    assert np.all(np.isnan(none_cart["cartesian_mm"]))


@pytest.mark.parametrize(
    ("overrides", "message"),
    [
        ({"joints_deg": np.zeros(5)}, "joints_deg must have 6 values"),
        ({"joints_deg": np.array([0, 0, 0, 0, 0, np.nan])}, "joints_deg must be finite"),
        ({"length_mm": -1.0}, "length_mm must be finite and positive"),
        ({"length_mm": float("nan")}, "length_mm must be finite and positive"),
        ({"raw_length_mm": np.zeros(3)}, "4 raw times but 3 raw lengths"),
        ({"raw_joints_deg": np.zeros((4, 5))}, "raw_joints_deg must be 4 x 6"),
        ({"cartesian_mm": np.zeros(2)}, "cartesian_mm must have 3 values"),
        ({"flags": 2**32}, "do not fit 32 bits"),
    ],
)
def test_to_rows_rejects_bad_records_naming_the_field(overrides: dict, message: str) -> None:
    with pytest.raises(StationError, match=message) as info:
        to_rows(_record(**overrides), 0, 0, "s.h5")
    assert "s.h5, plan pose 3" in str(info.value)


def test_pose_crc_sees_a_single_bit() -> None:
    row, raw = to_rows(_record(), 0, 0, "s.h5")
    before = pose_crc(row, raw)
    raw["length_mm"] = raw["length_mm"].copy()
    raw["length_mm"].view(np.uint64)[2] ^= 1
    assert pose_crc(row, raw) != before


def test_flags_are_distinct_single_bits() -> None:
    values = [flag.value for flag in PoseFlag if flag.value]
    assert len(values) == len(set(values))
    assert all(v & (v - 1) == 0 for v in values)


def test_messages_are_cut_at_a_character_boundary() -> None:
    text = "é" * 600  # 1200 bytes
    cut = _encode(text, 1024)
    assert len(cut) <= 1024 and cut.endswith(b"...")
    cut.decode("utf-8")  # still valid UTF-8
    assert _encode("short", 1024) == b"short"


def test_identity_is_flattened_and_typos_are_refused() -> None:
    attrs = _identity_attributes(
        {"robot": {"model": "IRB 120", "serial": "1"}, "indicator": {"register_map": {"L": 0}}},
        "s.h5",
    )
    assert attrs["robot_model"] == "IRB 120" and attrs["robot_controller"] == ""
    assert attrs["indicator_register_map"] == '{"L": 0}' and attrs["operator"] == ""
    with pytest.raises(StationError, match="unknown identity key"):
        _identity_attributes({"robots": {}}, "s.h5")
    with pytest.raises(StationError, match="unknown identity\\['robot'\\] key"):
        _identity_attributes({"robot": {"serail": "1"}}, "s.h5")
