"""Work on a thread for a screen, told back to it in messages.

A screen's device and disk work runs off the UI thread. `ScreenWorker` is the base of the
objects that do it for one screen: `in_thread` starts a textual thread worker on the
screen (one at a time per group), and the work ends in messages posted to the screen,
which textual hands to its `on_<worker>_<message>` methods on the UI thread (posting is
thread-safe). `Fatal` and `Notice` are shared by every worker: a loopback fake that broke
inside stops the app (`StationApp.stop_fatally`), a notice goes to the notice line.
"""

from __future__ import annotations

from collections.abc import Callable

from textual.message import Message
from textual.screen import Screen

from drivers.errors import FakeFailed


class ScreenWorker:
    """The base of a screen's workers (module docstring)."""

    class Fatal(Message, bubble=False):
        """The virtual cell broke inside: the app stops at once."""

        def __init__(self, error: FakeFailed) -> None:
            super().__init__()
            self.error = error

    class Notice(Message, bubble=False):
        """A line for the notice line."""

        def __init__(self, text: str, *, severity: str = "information",
                     timeout: float | None = None) -> None:
            super().__init__()
            self.text, self.severity, self.timeout = text, severity, timeout

    def __init__(self, screen: Screen) -> None:
        self.screen = screen

    def in_thread(self, work: Callable[[], None], group: str) -> None:
        """Run `work` on a thread, cancelling the group's earlier worker; an error it
        lets out is the worker's (logged), never the app's."""
        self.screen.run_worker(work, group=group, description=getattr(work, "__name__", ""),
                               exclusive=True, exit_on_error=False, thread=True)

    def post(self, message: Message) -> None:
        self.screen.post_message(message)

    def notice(self, text: str, *, severity: str = "information",
               timeout: float | None = None) -> None:
        self.post(ScreenWorker.Notice(text, severity=severity, timeout=timeout))
