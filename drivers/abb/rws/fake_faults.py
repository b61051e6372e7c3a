"""The fake controller's faults and the person at its FlexPendant.

Tests and the virtual cell set what goes wrong: `inject_status(503, count)` answers the
next requests with that status; `fail_next_move(msg)` makes the next StationMove request
end in a RAPID error. The pendant answers a remote client's request for manual-mode
privileges (RMMP) as its operator would: grant it after `answer_after_s`, deny it, or
never touch the pendant (the request then lapses, RWS 1.0 manual 3HAC050973, "Operations
on RMMP": "local client (like FP) need to accept this request with in 10 seconds").
"""

from __future__ import annotations

import threading
from collections import deque
from dataclasses import dataclass

PENDANT_ANSWERS = ("grant", "deny", "ignore")


@dataclass(frozen=True)
class Pendant:
    """What the operator does with an RMMP request: `answer` after `answer_after_s`."""

    answer: str = "grant"
    answer_after_s: float = 0.3

    def __post_init__(self) -> None:
        if self.answer not in PENDANT_ANSWERS:
            raise ValueError(f"pendant answer must be one of {', '.join(PENDANT_ANSWERS)}, "
                             f"got {self.answer!r}")
        if not self.answer_after_s >= 0:
            raise ValueError("pendant answer_after_s must be >= 0")


class Faults:
    """Injected HTTP statuses, the next move's failure, and the pendant's behaviour."""

    def __init__(self, pendant: Pendant | None = None) -> None:
        self._lock = threading.Lock()
        self._statuses: deque[int] = deque()
        self._fail_next: str | None = None
        self.pendant = pendant or Pendant()

    def inject_status(self, status: int, count: int = 1) -> None:
        """Answer the next `count` requests with HTTP `status` (before authentication)."""
        with self._lock:
            self._statuses.extend([int(status)] * int(count))

    def next_status(self) -> int | None:
        """The injected status for this request, or None."""
        with self._lock:
            return self._statuses.popleft() if self._statuses else None

    def fail_next_move(self, message: str = "simulated motion error") -> None:
        """Make the next move request end with sm_status = error and this sm_error."""
        with self._lock:
            self._fail_next = message

    def take_move_failure(self) -> str | None:
        """The failure planted for this move (once), or None."""
        with self._lock:
            failure, self._fail_next = self._fail_next, None
            return failure
