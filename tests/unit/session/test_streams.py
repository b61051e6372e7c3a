"""The flying collection's raw streams in HDF5: stored block by block, read back, kept
when the writer is killed, foreign files refused."""

from __future__ import annotations

from pathlib import Path

import h5py
import numpy as np
import pytest

from station.errors import StationError
from station.model.flight_timing import JointStream, Readings
from station.session.streams import StreamWriter, read_streams


def _block(start: float, n: int) -> tuple[JointStream, Readings]:
    t = start + np.arange(n) * 0.004
    q = np.column_stack([t * k for k in range(6)])
    return JointStream(t, q, q[:, :3]), Readings(t - 0.001, 400.0 + t)


def test_blocks_are_stored_with_their_clocks(tmp_path: Path) -> None:
    path = tmp_path / "flying.h5"
    writer = StreamWriter.create(path, {"cell": "x"}, {"t_s": [0.0, 1.0]})
    first, second = _block(0.0, 50), _block(0.2, 30)
    writer.append(*first)
    writer.append(*second)
    writer.close(complete=True)
    stored = read_streams(path)
    assert stored.complete and stored.config == {"cell": "x"}
    assert np.array_equal(stored.stream.time_s, np.r_[first[0].time_s, second[0].time_s])
    assert np.array_equal(stored.readings.length_mm,
                          np.r_[first[1].length_mm, second[1].length_mm])
    assert stored.resume_time_s == pytest.approx(second[0].time_s[-1])
    with h5py.File(path, "r") as f:
        assert f["egm/time_s"].attrs["clock"] == "controller"
        assert f["indicator/time_s"].attrs["clock"] == "host"


def test_a_writer_that_never_closed_keeps_its_blocks(tmp_path: Path) -> None:
    path = tmp_path / "flying.h5"
    writer = StreamWriter.create(path, {}, {})
    writer.append(*_block(0.0, 40))
    del writer  # killed: never closed
    stored = read_streams(path)
    assert not stored.complete and stored.readings.time_s.size == 40
    resumed = StreamWriter.resume(path)
    resumed.append(*_block(1.0, 10))
    resumed.close(complete=True)
    assert read_streams(path).stream.time_s.size == 50


def test_existing_and_foreign_files_are_refused(tmp_path: Path) -> None:
    foreign = tmp_path / "other.h5"
    with h5py.File(foreign, "w") as f:
        f.attrs["format"] = "something"
    with pytest.raises(StationError, match="not a flying collection"):
        read_streams(foreign)
    with pytest.raises(StationError, match="already exists"):
        StreamWriter.create(foreign, {}, {})


def test_a_file_killed_before_its_first_block_resumes_and_a_complete_one_does_not(
        tmp_path: Path) -> None:
    path = tmp_path / "flying.h5"
    StreamWriter.create(path, {}, {"t_s": [0.0]})  # killed before any block
    resumed = StreamWriter.resume(path)
    assert resumed.stored_until_s is None and resumed.plan == {"t_s": [0.0]}
    assert not resumed.complete
    resumed.append(*_block(0.0, 40))
    resumed.close(complete=True)
    again = StreamWriter.resume(path)
    assert again.complete and again.stored_until_s is not None
    again.close_unchanged()
    assert read_streams(path).complete


def test_reply_instants_are_kept_and_files_without_them_stay_readable(tmp_path: Path) -> None:
    stream, readings = _block(0.0, 40)
    timed = Readings(readings.time_s, readings.length_mm, readings.time_s + 0.002)
    path = tmp_path / "flying.h5"
    writer = StreamWriter.create(path, {}, {})
    writer.append(stream, timed)
    writer.close(complete=True)
    stored = read_streams(path).readings
    assert stored.reply_s is not None
    assert np.array_equal(stored.reply_s, timed.reply_s)
    # a file written before the column: no reply instants, and a resume appends without
    with h5py.File(path, "a") as f:
        del f["indicator/reply_s"]
    assert read_streams(path).readings.reply_s is None
    writer = StreamWriter.resume(path)
    writer.append(*_block(0.2, 10))
    writer.close(complete=True)
    again = read_streams(path)
    assert again.readings.reply_s is None and again.readings.time_s.size == 50
