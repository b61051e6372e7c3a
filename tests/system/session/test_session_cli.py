"""`station import`, `export`, `info` in a subprocess, and every kind of bad file."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import pytest

from station.session import SessionWriter
from tests.system.session.session_kill_writer import CONFIG, IDENTITY, make_plan, make_record

pytestmark = pytest.mark.system
ROOT = Path(__file__).resolve().parents[3]
RECORDING = ROOT / "recordings" / "robotcali_120.h5"


def station(*args: str | Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "station.cli", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )


def assert_clean_error(result: subprocess.CompletedProcess, path: Path, words: str) -> None:
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("station: error: ") and str(path) in lines[0]
    assert words in lines[0], lines[0]


def test_import_export_info_round_trip(tmp_path: Path, robotcali_csv: Path) -> None:
    session, back = tmp_path / "s.h5", tmp_path / "back.csv"
    result = station(
        "import", robotcali_csv, "--out", session, "--robot-serial", "120-1234",
        "--operator", "Ann", "--sensor-serial", "DS-1", "--controller", "IRC5",
    )  # fmt: skip
    assert result.returncode == 0, result.stderr
    assert "120 poses" in result.stdout
    assert station("import", robotcali_csv, "--out", session).returncode == 2  # no overwrite
    result = station("export", session, "--out", back)
    assert result.returncode == 0, result.stderr
    assert back.read_bytes() == robotcali_csv.read_bytes()
    result = station("info", session, "--json")
    assert result.returncode == 0, result.stderr
    info = json.loads(result.stdout)
    assert info["identity"]["robot"]["serial"] == "120-1234"
    assert info["identity"]["sensor"]["serial"] == "DS-1"
    assert info["identity"]["operator"] == "Ann"
    assert info["complete"] is True and info["poses"] == 120 and info["plan_poses"] == 120
    text = station("info", session).stdout
    for word in ("complete", "120 of 120", "Ann", "mm", "deg", "q6"):
        assert word in text


def test_export_refuses_to_overwrite_and_notes_incomplete(tmp_path: Path) -> None:
    out = tmp_path / "out.csv"
    out.write_text("keep me\n")
    assert_clean_error(station("export", RECORDING, "--out", out), out, "already exists")
    assert out.read_text() == "keep me\n"
    partial = tmp_path / "partial.h5"
    with SessionWriter.create(partial, IDENTITY, CONFIG, make_plan(5)) as writer:
        for i in (1, 2, 3):
            writer.append_pose(make_record(i))
    result = station("export", partial, "--out", tmp_path / "partial.csv")
    assert result.returncode == 0, result.stderr
    assert "incomplete (3 of 5 planned poses)" in result.stderr
    assert len((tmp_path / "partial.csv").read_text().splitlines()) == 4


def test_info_on_the_recording() -> None:
    result = station("info", RECORDING)
    assert result.returncode == 0, result.stderr
    assert "120 of 120 planned" in result.stdout


def _copy(tmp_path: Path, name: str) -> Path:
    path = tmp_path / name
    shutil.copyfile(RECORDING, path)
    return path


def test_corrupt_file_flipped_bytes_in_the_middle(tmp_path: Path) -> None:
    path = _copy(tmp_path, "corrupt.h5")
    data = bytearray(path.read_bytes())
    with h5py.File(RECORDING, "r") as f:  # the middle of the stored joint angles
        chunk = f["poses/joints_deg"].id.get_chunk_info(0)
        middle = chunk.byte_offset + chunk.size // 2
    for k in range(16):
        data[middle + k] ^= 0xFF
    path.write_bytes(bytes(data))
    assert_clean_error(station("info", path), path, "corrupt")


def test_corrupt_file_flipped_bytes_in_the_middle_of_a_collected_session(tmp_path: Path) -> None:
    path = tmp_path / "collected.h5"
    with SessionWriter.create(path, IDENTITY, CONFIG, make_plan(40)) as writer:
        for i in range(40):
            writer.append_pose(make_record(i))  # 50 raw samples each: raw data fills the file
        writer.close(complete=True)
    data = bytearray(path.read_bytes())
    middle = len(data) // 2
    for k in range(16):
        data[middle + k] ^= 0xFF
    path.write_bytes(bytes(data))
    assert_clean_error(station("info", path), path, "corrupt")


def test_corrupt_metadata_root_object_header(tmp_path: Path) -> None:
    path = _copy(tmp_path, "corrupt.h5")
    data = bytearray(path.read_bytes())
    root = int.from_bytes(data[36:44], "little")  # superblock v3: root object header address
    for k in range(8):
        data[root + 16 + k] ^= 0xFF
    path.write_bytes(bytes(data))
    assert_clean_error(station("info", path), path, "corrupt")


def test_truncated_file(tmp_path: Path) -> None:
    path = tmp_path / "truncated.h5"
    data = RECORDING.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    assert_clean_error(station("info", path), path, "truncated")


def test_foreign_hdf5_file(tmp_path: Path) -> None:
    path = tmp_path / "foreign.h5"
    with h5py.File(path, "w") as f:
        f["images"] = [[1, 2], [3, 4]]
    assert_clean_error(station("info", path), path, "not a station session")


def test_text_file(tmp_path: Path, robotcali_csv: Path) -> None:
    path = tmp_path / "poses.h5"
    shutil.copyfile(robotcali_csv, path)
    assert_clean_error(station("info", path), path, "not an HDF5 file")


def test_wrong_version(tmp_path: Path) -> None:
    path = _copy(tmp_path, "future.h5")
    with h5py.File(path, "r+") as f:
        f.attrs["version"] = 99
    assert_clean_error(station("info", path), path, "version 99 is not supported")


def test_missing_file(tmp_path: Path) -> None:
    path = tmp_path / "nope.h5"
    assert_clean_error(station("info", path), path, "no such file")


def _numbers_agree(a: object, b: object, where: str = "") -> None:
    if isinstance(a, dict):
        assert isinstance(b, dict) and a.keys() == b.keys(), where
        for key in a:
            # the robot's identity and the digest come from the file: a CSV records none
            if "elapsed" not in key and key not in ("source", "robot_serial", "controller",
                                                    "digest"):
                _numbers_agree(a[key], b[key], f"{where}.{key}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            _numbers_agree(x, y, f"{where}[{k}]")
    elif isinstance(a, float) and isinstance(b, float):
        assert abs(a - b) <= 1e-9, (where, a, b)
    else:
        assert a == b, (where, a, b)


def test_identify_agrees_on_csv_and_session(tmp_path: Path, robotcali_csv: Path) -> None:
    from station.cli import build_parser

    if "identify" not in build_parser().format_help():
        pytest.skip("`station identify` is not registered yet")
    results = []
    for source, name in ((robotcali_csv, "csv.json"), (RECORDING, "session.json")):
        out = tmp_path / name
        result = station("identify", source, "--method", "lm", "--cv", "0", "--out", out)
        assert result.returncode == 0, result.stderr
        results.append(json.loads(out.read_text()))
    _numbers_agree(results[0], results[1])
