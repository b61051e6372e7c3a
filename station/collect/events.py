"""What the acquisition procedure tells its subscribers: one kind, one payload type.

Every `CollectEvent` carries where it happened (time, plan index, k of n, attempt), a
one-line `message` for logs, and a `payload` whose type fixes the event's `kind`
(`EventKind`, a string enum: `event.kind == "accepted"` still reads naturally). Front ends
pick what they need by kind (`match event.payload: case Accepted(record=r): ...`), so
a renamed kind is a type error, not a silently unmatched string.
"""

from __future__ import annotations

import enum
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING, ClassVar

import numpy as np

if TYPE_CHECKING:
    from station.collect.samples import PoseCheck
    from station.session.record import PoseRecord


class EventKind(enum.StrEnum):
    """The kinds, in the order a pose meets them."""

    RUN_STARTED = "run_started"
    POSE_STARTED = "pose_started"
    MOVING = "moving"  # mover.move_to called
    AWAITING_MOVE = "awaiting_move"  # attended: waiting for confirm_moved() / skip()
    SETTLING = "settling"
    SAMPLING = "sampling"
    SAMPLED = "sampled"  # samples taken and checked
    AWAITING_REVIEW = "awaiting_review"  # attended: waiting for accept() / retake() / skip()
    ACCEPTED = "accepted"  # the pose is stored
    REJECTED = "rejected"  # this attempt failed its checks
    SKIPPED = "skipped"  # the pose is given up
    DEVICE_ERROR = "device_error"  # a device failed (or refused the move)
    DEVICE_LOST = "device_lost"  # a device stopped answering; its wrapper waits
    DEVICE_BACK = "device_back"  # it answers again
    PROGRESS = "progress"
    PAUSED = "paused"
    RESUMED = "resumed"
    STOPPED = "stopped"  # the run ends early (stop() or too many consecutive skips)
    RUN_FINISHED = "run_finished"


@dataclass(frozen=True)
class Progress:
    """Where the run stands. done = accepted + skipped; eta_s from the mean pose time."""

    KIND: ClassVar[EventKind] = EventKind.PROGRESS

    done: int
    total: int
    accepted: int
    skipped: int
    rejected: int
    elapsed_s: float
    eta_s: float | None
    last_spread_mm: float | None


@dataclass(frozen=True)
class PoseTiming:
    """Where one pose's time went, s. overhead = total minus the other three."""

    move_s: float = 0.0
    settle_s: float = 0.0
    sample_s: float = 0.0
    total_s: float = 0.0

    @property
    def overhead_s(self) -> float:
        return self.total_s - self.move_s - self.settle_s - self.sample_s


@dataclass(frozen=True)
class RunStarted:
    KIND: ClassVar[EventKind] = EventKind.RUN_STARTED
    n_poses: int
    attended: bool


@dataclass(frozen=True)
class PoseStarted:
    KIND: ClassVar[EventKind] = EventKind.POSE_STARTED
    target_deg: np.ndarray


@dataclass(frozen=True)
class Moving:
    KIND: ClassVar[EventKind] = EventKind.MOVING
    target_deg: np.ndarray


@dataclass(frozen=True)
class AwaitingMove:
    KIND: ClassVar[EventKind] = EventKind.AWAITING_MOVE
    target_deg: np.ndarray


@dataclass(frozen=True)
class Settling:
    KIND: ClassVar[EventKind] = EventKind.SETTLING


@dataclass(frozen=True)
class Sampling:
    KIND: ClassVar[EventKind] = EventKind.SAMPLING


@dataclass(frozen=True)
class Sampled:
    """The attempt's figures and its problems (`check.reasons` + `check.warnings`)."""

    KIND: ClassVar[EventKind] = EventKind.SAMPLED
    check: PoseCheck
    n_samples: int
    n_faulted: int

    @property
    def problems(self) -> tuple[str, ...]:
        return self.check.problems


@dataclass(frozen=True)
class AwaitingReview:
    """Attended: the operator decides; `overridable` False when only retake/skip remain."""

    KIND: ClassVar[EventKind] = EventKind.AWAITING_REVIEW
    check: PoseCheck

    @property
    def problems(self) -> tuple[str, ...]:
        return self.check.problems

    @property
    def overridable(self) -> bool:
        return self.check.overridable


@dataclass(frozen=True)
class Accepted:
    KIND: ClassVar[EventKind] = EventKind.ACCEPTED
    record: PoseRecord
    timing: PoseTiming


@dataclass(frozen=True)
class Rejected:
    KIND: ClassVar[EventKind] = EventKind.REJECTED
    reasons: tuple[str, ...]


@dataclass(frozen=True)
class Skipped:
    KIND: ClassVar[EventKind] = EventKind.SKIPPED
    reason: str


@dataclass(frozen=True)
class DeviceFailed:
    """A device error (the driver's one line); `refused`: the controller refused the move."""

    KIND: ClassVar[EventKind] = EventKind.DEVICE_ERROR
    error: str
    refused: bool = False


@dataclass(frozen=True)
class DeviceLost:
    KIND: ClassVar[EventKind] = EventKind.DEVICE_LOST
    device: str  # "indicator" or "joints"
    error: str


@dataclass(frozen=True)
class DeviceBack:
    KIND: ClassVar[EventKind] = EventKind.DEVICE_BACK
    device: str
    outage_s: float


@dataclass(frozen=True)
class Paused:
    KIND: ClassVar[EventKind] = EventKind.PAUSED


@dataclass(frozen=True)
class Resumed:
    KIND: ClassVar[EventKind] = EventKind.RESUMED


@dataclass(frozen=True)
class Stopped:
    KIND: ClassVar[EventKind] = EventKind.STOPPED
    reason: str
    progress: Progress


@dataclass(frozen=True)
class RunFinished:
    KIND: ClassVar[EventKind] = EventKind.RUN_FINISHED
    progress: Progress


Payload = (RunStarted | PoseStarted | Moving | AwaitingMove | Settling | Sampling | Sampled
           | AwaitingReview | Accepted | Rejected | Skipped | DeviceFailed | DeviceLost
           | DeviceBack | Progress | Paused | Resumed | Stopped | RunFinished)
PAYLOADS: dict[EventKind, type] = {cls.KIND: cls for cls in Payload.__args__}  # type: ignore[attr-defined]


@dataclass(frozen=True)
class CollectEvent:
    """One thing that happened. time_s: epoch s; k: 1-based within the run of n poses."""

    time_s: float
    payload: Payload
    message: str = ""
    plan_index: int | None = None
    k: int = 0
    n: int = 0
    attempt: int = 0

    @property
    def kind(self) -> EventKind:
        return self.payload.KIND


Subscriber = Callable[[CollectEvent], None]
