"""The event log's structured fields: a version-2 row names the plan pose it is about
(checksummed with the rest of the row); a version-1 file, which names the pose only in
its messages, is still read (the pose taken from the message) and resumed in its own
layout."""

from __future__ import annotations

from pathlib import Path

import h5py
import pytest

from station.errors import StationError
from station.session import SessionWriter, read_session, schema
from station.session.audit import given_up, skipped_poses
from tests.system.session.session_kill_writer import CONFIG, IDENTITY, make_plan, make_record

pytestmark = pytest.mark.system


def _skips_then_resume(path: Path) -> None:
    """Plan poses 0..5: 1 and 3 skipped, 3 collected after a resume."""
    with SessionWriter.create(path, IDENTITY, CONFIG, make_plan(6)) as writer:
        for i in range(6):
            if i in (1, 3):
                writer.log_event("skipped", schema.pose_message(i, "rejected 3 times"),
                                 plan_index=i)
            else:
                writer.append_pose(make_record(i))
        writer.log_event("note", "plan pose 5: mentioned, but not about it")
        writer.close(complete=False)
    with SessionWriter.resume(path) as writer:
        writer.append_pose(make_record(3))
        writer.close(complete=False)


def test_a_version_2_event_carries_its_plan_pose(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _skips_then_resume(path)
    session = read_session(path)
    assert session.version == schema.VERSION == 2
    by_kind = {e.kind: e.plan_index for e in session.events}
    assert by_kind["note"] is None and by_kind["create"] is None  # said, not about a pose
    assert [(s.plan_index, s.reason, s.collected_later) for s in skipped_poses(session)] == [
        (1, "rejected 3 times", False), (3, "rejected 3 times", True)]
    assert [s.plan_index for s in given_up(session)] == [1]


def test_the_plan_index_is_checksummed(tmp_path: Path) -> None:
    path = tmp_path / "s.h5"
    _skips_then_resume(path)
    row = next(i for i, e in enumerate(read_session(path).events) if e.plan_index == 1)
    with h5py.File(path, "r+") as f:
        f["events/plan_index"][row] = 2  # the log says another pose was given up
    with pytest.raises(StationError, match=f"event {row} fails its checksum"):
        read_session(path)


def test_a_version_1_session_is_read_and_resumed_in_its_own_layout(tmp_path: Path,
                                                                   monkeypatch) -> None:
    path = tmp_path / "old.h5"
    with monkeypatch.context() as old:  # what the writer of version 1 made
        old.setattr(schema, "VERSION", 1)
        with SessionWriter.create(path, IDENTITY, CONFIG, make_plan(4)) as writer:
            writer.append_pose(make_record(0))
            writer.log_event("reject", "plan pose 2, attempt 1: length spread 0.2 mm")
            writer.log_event("skipped", "plan pose 2: rejected 3 times; last: spread")
            writer.close(complete=False)
    with h5py.File(path, "r") as f:
        assert "plan_index" not in f["events"]
    with SessionWriter.resume(path) as writer:  # today's writer, on the old file
        writer.log_event("skipped", schema.pose_message(3, "skipped by the operator"),
                         plan_index=3)
        writer.append_pose(make_record(1))
        writer.close(complete=False)
    session = read_session(path)
    assert session.version == 1
    events = {(e.kind, e.plan_index) for e in session.events}
    assert {("reject", 2), ("skipped", 2), ("skipped", 3), ("resume", None)} <= events
    assert schema.event_kind("reject") == schema.event_kind("rejected") == "rejected"
    assert [(s.plan_index, s.reason) for s in given_up(session)] == [
        (2, "rejected 3 times; last: spread"), (3, "skipped by the operator")]
