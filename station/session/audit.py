"""The session's audit trail: which skipped plan poses are still missing, and why.

The collector logs a skip as an event of kind "skipped" whose `plan_index` field names
the pose and whose message is "plan pose N: reason" (station.collect.procedure; a
version-1 file names the pose in the message only, and the reader takes it from there). A
resumed run may collect a pose an earlier run gave up: the skip event stays in the log (it
happened), but the pose is in the data now. `skipped_poses` tells the two apart, so the
certificate and `station info` list as "given up" only the poses that are really missing,
and show the later collection of the others.
"""

from __future__ import annotations

from dataclasses import dataclass

from station.session.reader import Event, Session
from station.session.schema import SKIPPED, event_kind, pose_text


@dataclass(frozen=True)
class SkippedPose:
    """One skip event: when, which plan pose (None if the event names none), why, and
    whether the pose was collected later (by a resumed run)."""

    event: Event
    plan_index: int | None
    reason: str
    collected_later: bool


def skipped_poses(session: Session) -> list[SkippedPose]:
    """Every skip event in log order, each marked whether the pose is in the data now."""
    done = session.done_plan_indices
    out = []
    for event in session.events:
        if event_kind(event.kind) != SKIPPED:
            continue
        index = event.plan_index
        reason = event.message if index is None else pose_text(index, event.message)
        out.append(SkippedPose(event, index, reason, index is not None and index in done))
    return out


def given_up(session: Session) -> list[SkippedPose]:
    """The skipped poses that are still not in the data."""
    return [s for s in skipped_poses(session) if not s.collected_later]
