"""What a command tells on stderr while a long step works (planning, say).

`StageProgress` is a progress(stage, text) callback: quiet for a step that ends within
`QUIET_S` (bad input stays one line), then the stage in progress, each later stage as it
starts, and the same stage again every `REPEAT_S` while it lasts, so no step is silent
for longer than that. A step that reports through a function (`run`, `certify`: stdout,
with their report) tells it there, so that stderr keeps to its one line of error and a
silent report (the benchmarks') stays silent.
"""

from __future__ import annotations

import sys
import threading
import time
from collections.abc import Callable

QUIET_S = 5.0
REPEAT_S = 5.0


def _to_stderr(line: str) -> None:
    sys.stderr.write(line + "\n")
    sys.stderr.flush()


class StageProgress:
    """Use as a context manager around the step; call it with (stage, text)."""

    def __init__(self, what: str, first: str = "starting",
                 say: Callable[[str], None] | None = None) -> None:
        """say(line): where the lines go (default: stderr, flushed)."""
        self.what, self.say = what, say or _to_stderr
        self._started = time.monotonic()
        self._text, self._said = first, False
        self._done = threading.Event()
        self._lock = threading.Lock()
        self._thread = threading.Thread(target=self._beat, daemon=True)

    def __call__(self, stage: str, text: str) -> None:
        with self._lock:
            self._text = text
            if self._said and not self._done.is_set():
                self._say()

    def _say(self) -> None:
        elapsed = time.monotonic() - self._started
        self.say(f"{self.what} ({elapsed:.0f} s): {self._text}")

    def _beat(self) -> None:
        if self._done.wait(QUIET_S):
            return
        while True:
            with self._lock:
                if self._done.is_set():
                    return
                self._said = True
                self._say()
            if self._done.wait(REPEAT_S):
                return

    def stop(self) -> None:
        """No more lines (the step now tells its own progress)."""
        self._done.set()

    def until(self, report: Callable[[str], None]) -> Callable[[str], None]:
        """`report` that first stops these lines: the step's own first line ends them."""
        def said(line: str) -> None:
            self.stop()
            report(line)
        return said

    def __enter__(self) -> StageProgress:
        self._thread.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self._done.set()
        self._thread.join()
