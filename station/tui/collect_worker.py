"""The collection's threads, for the collection screen: the run itself, and the move of
the robot the operator asked for (key g).

`CollectionWorker.start` runs `CollectionRun.run()` on a thread; the run's events reach
the screen through the app's `CollectBus`, its end through a message here: `Ended` with
the procedure's summary, or `Failed` with the error that stopped it (a failed session
write, never silently), or `Fatal` (a loopback fake that broke inside). `move` drives the
robot to a pose's target through the controller and ends in `Arrived` or `MoveFailed`.
"""

from __future__ import annotations

from functools import partial

from textual.message import Message

from drivers.errors import FakeFailed
from station import run as steps
from station.collect import procedure, sources
from station.tui.screen_worker import ScreenWorker


class CollectionWorker(ScreenWorker):
    """The threads of one collection screen (module docstring)."""

    class Ended(Message, bubble=False):
        """The run is over: its summary."""

        def __init__(self, summary: procedure.CollectSummary) -> None:
            super().__init__()
            self.summary = summary

    class Failed(Message, bubble=False):
        """The run stopped on an error (already recorded as the run's `error`)."""

        def __init__(self, error: str) -> None:
            super().__init__()
            self.error = error

    class Arrived(Message, bubble=False):
        """The robot stands at the target it was sent to."""

    class MoveFailed(Message, bubble=False):
        def __init__(self, error: str) -> None:
            super().__init__()
            self.error = error

    def start(self, run: steps.CollectionRun) -> None:
        self.in_thread(partial(self._collect, run), group="collect")

    def _collect(self, run: steps.CollectionRun) -> None:
        try:
            summary = run.run()
        except FakeFailed as exc:
            run.error = str(exc)
            self.post(ScreenWorker.Fatal(exc))
            return
        except Exception as exc:  # a failed session write stops the run: never silently
            run.error = str(exc)
            self.post(CollectionWorker.Failed(str(exc)))
            return
        self.post(CollectionWorker.Ended(summary))

    def move(self, mover: sources.RobotMover, target_deg: list[float], timeout_s: float) -> None:
        """Drive the robot to `target_deg` (deg) within `timeout_s` (s)."""
        self.in_thread(partial(self._move, mover, target_deg, timeout_s), group="go")

    def _move(self, mover: sources.RobotMover, target_deg: list[float],
              timeout_s: float) -> None:
        try:
            mover.move_to(target_deg, timeout_s=timeout_s)
        except FakeFailed as exc:
            self.post(ScreenWorker.Fatal(exc))
            return
        except Exception as exc:  # device errors: a notice and the key again
            self.post(CollectionWorker.MoveFailed(str(exc)))
            return
        self.post(CollectionWorker.Arrived())
