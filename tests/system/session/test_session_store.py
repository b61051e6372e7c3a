"""Session store on real files: round trips, resume, locking, validation, the recording."""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import pytest

from station.errors import StationError
from station.model.data import read_csv
from station.session import PoseFlag, SessionWriter, read_poses, read_session
from station.session.convert import export_csv, import_csv
from station.session.pose_files import load_poses
from station.session.schema import IDENTITY_FIELDS
from station.session.superblock import read_superblock
from tests.system.session.session_kill_writer import CONFIG, IDENTITY, make_plan, make_record

pytestmark = pytest.mark.system
ROOT = Path(__file__).resolve().parents[3]
RECORDING = ROOT / "recordings" / "robotcali_120.h5"
FIELDS = (
    "plan_index",
    "t_start_s",
    "t_end_s",
    "joints_deg",
    "joints_spread_deg",
    "cartesian_mm",
    "cartesian_spread_mm",
    "length_mm",
    "length_spread_mm",
    "n_samples",
    "flags",
    "raw_time_s",
    "raw_length_mm",
    "raw_joints_deg",
)


def _same_bits(a: object, b: object) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return np.asarray(a).tobytes() == np.asarray(b).tobytes()


def _write(path: Path, indices, n_plan: int = 12, complete: bool = True) -> None:
    with SessionWriter.create(path, IDENTITY, CONFIG, make_plan(n_plan)) as writer:
        for i in indices:
            writer.append_pose(make_record(i))
        writer.log_event("note", "operator says hi")
        if complete:
            writer.close(complete=True)


def test_poses_read_back_bit_for_bit_with_identity_config_and_events(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, range(12))
    s = read_session(path)
    assert s.complete and s.version == 2 and s.n_poses == 12
    assert s.attributes["format"] == "station-session"
    # what was given reads back; the identity fields it did not give read back as ""
    expected = {group: dict.fromkeys(fields, "") for group, fields in IDENTITY_FIELDS.items()}
    for group, given in IDENTITY.items():
        if isinstance(given, dict):
            expected[group].update(given)
        else:
            expected[group] = given
    assert s.identity == expected
    assert s.config == CONFIG
    assert np.array_equal(s.plan_joints_deg, make_plan(12))
    for row in range(12):
        got, want = s.record(row), make_record(row)
        for name in FIELDS:
            assert _same_bits(getattr(got, name), getattr(want, name)), (row, name)
    assert [e.kind for e in s.events] == ["create", "note", "close"]
    assert s.events[1].message == "operator says hi"
    assert len(s.raw) == 12 * 50
    assert s.raw.for_pose(5).length_mm.tobytes() == make_record(5).raw_length_mm.tobytes()
    assert s.attributes["completed"].endswith("Z") and s.created.endswith("Z")


def test_every_dataset_has_units(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, range(3))
    missing: list[str] = []
    with h5py.File(path, "r") as f:
        f.visititems(
            lambda name, obj: (
                missing.append(name)
                if isinstance(obj, h5py.Dataset) and "units" not in obj.attrs
                else None
            )
        )
        assert f["poses/length_mm"].attrs["units"] == "mm"
        assert f["poses/joints_deg"].attrs["units"] == "deg"
        assert f["raw/time_s"].attrs["units"] == "s"
    assert missing == []


def test_context_manager_without_complete_leaves_it_incomplete(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, range(4), complete=False)
    s = read_session(path)
    assert not s.complete and s.n_poses == 4
    assert read_superblock(path).status_flags == 0  # closed cleanly: any viewer opens it


def test_exception_in_the_block_is_logged_and_the_session_stays_incomplete(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    with (
        pytest.raises(RuntimeError),
        SessionWriter.create(path, IDENTITY, CONFIG, make_plan(5)) as writer,
    ):
        writer.append_pose(make_record(0))
        raise RuntimeError("indicator unplugged")
    s = read_session(path)
    assert not s.complete and s.n_poses == 1
    assert s.events[-1].kind == "abort" and "indicator unplugged" in s.events[-1].message


def test_resume_continues_after_the_last_pose_and_rewrites_nothing(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, [0, 2, 4], n_plan=6, complete=False)
    with h5py.File(path, "r") as f:
        before = f["poses/length_mm"][:3].tobytes(), f["raw/time_s"][:150].tobytes()
    writer = SessionWriter.resume(path)
    assert writer.done_plan_indices == {0, 2, 4}
    assert np.array_equal(writer.plan_joints_deg, make_plan(6)) and writer.config == CONFIG
    for i in sorted(set(range(6)) - writer.done_plan_indices):
        writer.append_pose(make_record(i))
    writer.close(complete=True)
    s = read_session(path)
    assert s.complete and sorted(s.poses.plan_index.tolist()) == list(range(6))
    with h5py.File(path, "r") as f:
        after = f["poses/length_mm"][:3].tobytes(), f["raw/time_s"][:150].tobytes()
    assert after == before
    assert [e.kind for e in s.events].count("resume") == 1
    with pytest.raises(StationError, match="complete; nothing to resume"):
        SessionWriter.resume(path)


def test_resume_drops_a_partial_pose_above_the_counter(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, [0, 1], n_plan=4, complete=False)
    with h5py.File(path, "r+") as f:  # what a kill between data and counter leaves
        for name in ("poses/length_mm", "poses/plan_index", "raw/time_s"):
            f[name].resize(f[name].shape[0] + 1, axis=0)
    assert read_session(path).n_poses == 2
    writer = SessionWriter.resume(path)
    assert writer.n_poses == 2
    writer.append_pose(make_record(3))
    writer.close(complete=True)
    s = read_session(path)
    assert s.poses.plan_index.tolist() == [0, 1, 3]
    assert "discarded a partial pose" in [e for e in s.events if e.kind == "resume"][0].message


def test_one_writer_per_file_and_no_duplicates_or_strangers(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    writer = SessionWriter.create(path, IDENTITY, CONFIG, make_plan(3))
    try:
        with pytest.raises(StationError, match="another writer"):
            SessionWriter.resume(path)
        writer.append_pose(make_record(1))
        with pytest.raises(StationError, match="plan pose 1 is already stored"):
            writer.append_pose(make_record(1))
        with pytest.raises(StationError, match="outside the plan"):
            writer.append_pose(make_record(3))
        assert read_session(path).n_poses == 1  # readable while the writer is open
    finally:
        writer.close()
    with pytest.raises(StationError, match="already exists"):
        SessionWriter.create(path, IDENTITY, CONFIG, make_plan(3))
    with pytest.raises(StationError, match="closed"):
        writer.append_pose(make_record(0))


def test_create_refuses_bad_plans_configs_and_suffixes(tmp_path: Path) -> None:
    with pytest.raises(StationError, match="P x 6"):
        SessionWriter.create(tmp_path / "a.h5", {}, {}, np.zeros((3, 5)))
    with pytest.raises(StationError, match="JSON"):
        SessionWriter.create(tmp_path / "b.h5", {}, {"x": object()}, np.zeros((3, 6)))
    with pytest.raises(StationError, match=".h5 or .hdf5"):
        SessionWriter.create(tmp_path / "c.csv", {}, {}, np.zeros((3, 6)))
    assert list(tmp_path.iterdir()) == []


def test_read_poses_gives_cartesian_only_when_every_pose_has_it(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, range(1, 5))  # plan pose 5k has no controller position; 1..4 all have it
    data = read_poses(path)
    assert data.cartesian_mm is not None and data.cartesian_mm.shape == (4, 3)
    assert data.source == str(path)
    path2 = tmp_path / "t.h5"
    _write(path2, range(0, 4))
    assert read_poses(path2).cartesian_mm is None
    flags = read_session(path2).poses.flags
    assert flags[0] & PoseFlag.NO_CARTESIAN


def test_inconsistent_row_counts_are_reported(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, range(3))
    with h5py.File(path, "r+") as f:
        value = f["committed"][()]
        value["poses"] = 5
        f["committed"][()] = value
    with pytest.raises(StationError, match="inconsistent row counts") as info:
        read_session(path)
    assert str(path) in str(info.value)
    path2 = tmp_path / "t.h5"
    _write(path2, range(3))
    with h5py.File(path2, "r+") as f:
        f["poses/flags"].resize(4, axis=0)
    with pytest.raises(StationError, match="inconsistent row counts"):
        read_session(path2)


def test_a_file_left_open_by_a_plain_writer_is_still_readable(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, range(3))
    data = bytearray(path.read_bytes())
    from station.session.superblock import lookup3

    data[11] = 0x01  # WRITE_ACCESS only, as a killed non-SWMR writer leaves it
    data[44:48] = lookup3(bytes(data[:44])).to_bytes(4, "little")
    path.write_bytes(bytes(data))
    assert read_session(path).n_poses == 3
    assert path.read_bytes()[11] == 0x01  # the reader did not touch the file


def test_every_flipped_byte_is_reported_or_harmless(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, range(12))
    original = path.read_bytes()
    reference = read_session(path)
    detected = 0
    positions = range(64, len(original), len(original) // 97)
    for pos in positions:
        damaged = bytearray(original)
        for k in range(8):
            damaged[pos + k] ^= 0x5A
        path.write_bytes(bytes(damaged))
        try:
            s = read_session(path)
        except StationError as exc:
            assert str(path) in str(exc) and "\n" not in str(exc)
            detected += 1
            continue
        # Undetected only if the bytes were unused: every value still identical.
        for row in range(s.n_poses):
            for name in FIELDS:
                assert _same_bits(
                    getattr(s.record(row), name), getattr(reference.record(row), name)
                )
    assert detected >= 0.3 * len(positions)  # the rest fell in allocated, unused space


def test_a_flipped_bit_in_any_stored_value_is_reported(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _write(path, range(12))
    original = path.read_bytes()
    targets: list[tuple[str, int]] = []
    with h5py.File(path, "r") as f:

        def visit(name: str, obj: object) -> None:
            if not isinstance(obj, h5py.Dataset) or obj.shape == (0,) or obj.size == 0:
                return
            if name == "committed":
                return  # the counter is checked by the row-count tests
            used = obj.size * obj.dtype.itemsize
            if obj.chunks:
                start = obj.id.get_chunk_info(0).byte_offset
                used = min(used, int(np.prod(obj.chunks)) * obj.dtype.itemsize)
            else:
                start = obj.id.get_offset()
            targets.append((name, start + used // 2))

        f.visititems(visit)
    assert len(targets) > 15
    for name, pos in targets:
        damaged = bytearray(original)
        damaged[pos] ^= 0x10
        path.write_bytes(bytes(damaged))
        with pytest.raises(StationError, match="corrupt|inconsistent") as info:
            read_session(path)
        assert str(path) in str(info.value), name


def test_the_recording_reads_back_exactly_equal_to_the_csv(robotcali_csv: Path) -> None:
    csv = read_csv(robotcali_csv)
    session = load_poses(RECORDING)
    assert session.joints_deg.tobytes() == csv.joints_deg.tobytes()
    assert session.length_mm.tobytes() == csv.length_mm.tobytes()
    assert session.cartesian_mm.tobytes() == csv.cartesian_mm.tobytes()
    s = read_session(RECORDING)
    assert s.complete and np.all(s.poses.flags & PoseFlag.IMPORTED)
    assert s.config["source"]["file"] == robotcali_csv.name


def test_csv_to_session_to_csv_is_exact(tmp_path: Path, robotcali_csv: Path) -> None:
    session_path, csv_path = tmp_path / "s.h5", tmp_path / "back.csv"
    assert import_csv(robotcali_csv, session_path, {"operator": "test"}) == 120
    assert export_csv(session_path, csv_path) == 120
    assert csv_path.read_bytes() == robotcali_csv.read_bytes()
    a, b = load_poses(robotcali_csv), load_poses(session_path)
    for name in ("joints_deg", "length_mm", "cartesian_mm"):
        assert np.array_equal(getattr(a, name), getattr(b, name))


def test_joints_only_csv_round_trips_without_cartesian(tmp_path: Path, robotcali_csv: Path) -> None:
    lines = robotcali_csv.read_text().splitlines()
    joints_only = tmp_path / "q.csv"
    joints_only.write_text("\n".join(",".join(line.split(",")[3:]) for line in lines) + "\n")
    session_path, back = tmp_path / "q.h5", tmp_path / "back.csv"
    import_csv(joints_only, session_path, {})
    assert read_poses(session_path).cartesian_mm is None
    assert read_session(session_path).poses.flags[0] & PoseFlag.NO_CARTESIAN
    export_csv(session_path, back)
    assert back.read_text() == joints_only.read_text()


def test_info_json_summary_of_the_recording() -> None:
    from station.session.summary import summarize

    summary = summarize(read_session(RECORDING))
    json.dumps(summary)
    assert summary["poses"] == 120 and summary["complete"] is True
    assert summary["time_span"]["duration_s"] is None
    low, high = summary["length_range_mm"]
    assert 0 < low < high
    assert len(summary["joint_ranges_deg"]) == 6


FULL_DISK_WRITER = """
import resource, signal, sys
from pathlib import Path
from station.errors import StationError
from station.session import SessionWriter
from tests.system.session.session_kill_writer import CONFIG, IDENTITY, make_plan, make_record

signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # writes past the limit fail with EFBIG
writer = SessionWriter.create(Path(sys.argv[1]), IDENTITY, CONFIG, make_plan(200))
resource.setrlimit(resource.RLIMIT_FSIZE, (300_000, 300_000))
try:
    for i in range(200):
        writer.append_pose(make_record(i))
        print("written", i, flush=True)
except StationError as exc:
    print("failed", exc, flush=True)
try:
    writer.close(complete=True)
except StationError as exc:
    print("close", exc, flush=True)
"""


def test_a_full_disk_keeps_every_committed_pose_and_the_session_resumes(tmp_path: Path) -> None:
    import subprocess
    import sys

    path = tmp_path / "full.h5"
    result = subprocess.run(
        [sys.executable, "-c", FULL_DISK_WRITER, str(path)],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=60,
    )
    lines = result.stdout.splitlines()
    written = [int(x.split()[1]) for x in lines if x.startswith("written")]
    failed = [x for x in lines if x.startswith("failed")]
    assert 10 < len(written) < 200 and len(failed) == 1, result.stdout + result.stderr
    assert "writing plan pose" in failed[0] and "File too large" in failed[0]
    assert any("not marked complete" in x for x in lines)
    s = read_session(path)
    assert not s.complete
    assert s.poses.plan_index.tolist() == written
    for row, i in enumerate(written):
        for name in FIELDS:
            assert _same_bits(getattr(s.record(row), name), getattr(make_record(i), name))
    writer = SessionWriter.resume(path)  # space is back
    for i in range(200):
        if i not in writer.done_plan_indices:
            writer.append_pose(make_record(i))
    writer.close(complete=True)
    s = read_session(path)
    assert s.complete and s.poses.plan_index.tolist() == list(range(200)) and not s.short


def _zero_the_free_space_size(path: Path) -> int:
    """Damage `path` as a fuzzed file that hung HDF5 was damaged: the global heap's
    free-space object (index 0, after the root attributes' strings) recorded with size 0.
    Returns the collection's offset."""
    data = bytearray(path.read_bytes())
    at = data.index(b"GCOL")
    end = at + int.from_bytes(data[at + 8 : at + 16], "little")
    p = at + 16
    while p + 16 <= end:
        index = int.from_bytes(data[p : p + 2], "little")
        size = int.from_bytes(data[p + 8 : p + 16], "little")
        if index == 0:
            data[p + 8 : p + 16] = bytes(8)
            path.write_bytes(bytes(data))
            return at
        p += 16 + -(-size // 8) * 8
    raise AssertionError("no free-space object in the global heap")


READ_ONE_SESSION = """
import sys
from station.errors import StationError
from station.session import read_session
try:
    read_session(sys.argv[1])
except StationError as exc:
    print(exc)
"""


@pytest.mark.timeout(30)
def test_a_global_heap_that_would_hang_hdf5_is_refused_in_one_line(tmp_path: Path) -> None:
    import subprocess
    import sys

    from station.session.global_heap import endless_collection

    path = tmp_path / "s.h5"
    _write(path, range(3))
    assert endless_collection(path) is None
    at = _zero_the_free_space_size(path)
    before = path.read_bytes()
    # HDF5 loops inside C with the GIL held (no timer or thread can stop it): a child
    # process with a time limit is what can tell a hang from an answer.
    result = subprocess.run(
        [sys.executable, "-c", READ_ONE_SESSION, str(path)],
        capture_output=True, text=True, cwd=ROOT, timeout=10,
    )
    assert result.stdout.strip() == (
        f"{path}: corrupt session file (the HDF5 global heap at byte {at} is damaged)"
    ), result.stderr
    assert path.read_bytes() == before
    for recording in sorted((ROOT / "recordings").glob("*.h5")):
        assert endless_collection(recording) is None, recording
