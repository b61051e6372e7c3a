"""The "Next:" line: what the operator does next, in plain words, on every screen."""

from __future__ import annotations

from rich.markup import escape
from textual.reactive import reactive
from textual.widgets import Static


class NextStep(Static):
    """'Next: <text>'; set `text` (plain words, not markup) to change it."""

    text = reactive("", layout=True)

    def __init__(self, text: str = "", **kwargs) -> None:
        kwargs.setdefault("classes", "next-step")
        super().__init__("", **kwargs)
        self.set_reactive(NextStep.text, text)

    def render(self) -> str:
        return f"[b]Next:[/b] {escape(self.text)}" if self.text else ""
