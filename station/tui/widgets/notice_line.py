"""The notice line: the app's notifications in a line of their own above the footer.

Textual's toasts float over the screen and covered the figures the operator was reading
(the identification summary, for about 5 s). Every screen of the station therefore keeps
one line for them: the newest notice, coloured by severity, until its time is up; a
longer one takes up to three lines, pushing the log or the form up, never covering it.
`StationApp.notify` sends a notice here when the screen has this line (dialogs do not:
they keep the toast).
"""

from __future__ import annotations

from rich.markup import escape
from textual.reactive import reactive
from textual.timer import Timer
from textual.widgets import Static

SEVERITY_STYLE = {"information": "", "warning": "yellow", "error": "bold red"}
DEFAULT_TIMEOUT_S = 6.0


class NoticeLine(Static):
    """The newest notification (see the module docstring)."""

    text = reactive("", layout=True)
    severity = reactive("information")

    def __init__(self, **kwargs) -> None:
        super().__init__("", **kwargs)
        self._timer: Timer | None = None

    def show(self, message: str, title: str = "", severity: str = "information",
             timeout_s: float | None = None) -> None:
        """Show one notice (plain text, not markup) for timeout_s seconds."""
        head = f"{title}: " if title else ""
        self.severity = severity
        self.text = head + " ".join(message.split("\n"))
        if self._timer is not None:
            self._timer.stop()
        self._timer = self.set_timer(timeout_s or DEFAULT_TIMEOUT_S, self.clear)

    def clear(self) -> None:
        self.text = ""

    def render(self) -> str:
        if not self.text:
            return ""
        style = SEVERITY_STYLE.get(self.severity, "")
        mark = {"warning": "▲ ", "error": "✖ "}.get(self.severity, "● ")
        body = escape(mark + self.text)
        return f"[{style}]{body}[/{style}]" if style else body
