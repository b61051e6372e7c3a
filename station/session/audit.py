"""The session's audit trail: which skipped plan poses are still missing, and why.

The collector logs a skip as an event "skipped" with the message "plan pose N: reason"
(station.collect.procedure). A resumed run may collect a pose an earlier run gave up: the skip event
stays in the log (it happened), but the pose is in the data now. `skipped_poses` tells the
two apart, so the certificate and `station info` list as "given up" only the poses that are
really missing, and show the later collection of the others.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from station.session.reader import Event, Session

SKIP_EVENT_KINDS = ("skipped", "skip")
_PLAN_POSE = re.compile(r"\bplan pose (\d+)\b")


@dataclass(frozen=True)
class SkippedPose:
    """One skip event: when, which plan pose (None if the message names none), why, and
    whether the pose was collected later (by a resumed run)."""

    event: Event
    plan_index: int | None
    reason: str
    collected_later: bool


def plan_index_of(message: str) -> int | None:
    """The plan pose an event message names ("plan pose 12: ..."), or None."""
    match = _PLAN_POSE.search(message)
    return int(match.group(1)) if match else None


def skipped_poses(session: Session) -> list[SkippedPose]:
    """Every skip event in log order, each marked whether the pose is in the data now."""
    done = session.done_plan_indices
    out = []
    for event in session.events:
        if event.kind not in SKIP_EVENT_KINDS:
            continue
        index = plan_index_of(event.message)
        reason = event.message
        if index is not None:
            reason = event.message.split(":", 1)[1].strip() if ":" in event.message else ""
        out.append(SkippedPose(event, index, reason, index is not None and index in done))
    return out


def given_up(session: Session) -> list[SkippedPose]:
    """The skipped poses that are still not in the data."""
    return [s for s in skipped_poses(session) if not s.collected_later]
