"""Text with a hanging indent: a long value wraps under itself, not under its label, so a
label column ("Calibration  ...", "✖ Indicator  ...") stays readable at 80 columns."""

from __future__ import annotations

from typing import Any

from rich.padding import Padding
from rich.text import Text


def hanging(markup: str, indent: int, *, first: int = 0) -> Any:
    """Markup wrapped with its first line indented by `first` columns and the lines after
    it by `indent` (a hanging indent), so a long error or hint reads as one block."""
    return _Hanging(Text.from_markup(markup), first, indent)


class _Hanging:
    """A rich renderable: `text` wrapped to the width left of `indent`, its first line
    indented by `first`, the rest by `indent`."""

    def __init__(self, text: Text, first: int, indent: int) -> None:
        self.text, self.first, self.indent = text, first, indent

    def __rich_console__(self, console: Any, options: Any) -> Any:
        width = options.max_width
        head = self.text.wrap(console, max(width - self.first, 10))[0]
        yield Padding(head, (0, 0, 0, self.first))
        rest = self.text[len(head.plain):]
        rest = rest[len(rest.plain) - len(rest.plain.lstrip()):]  # the break's spaces
        if rest.plain:
            for line in rest.wrap(console, max(width - self.indent, 10)):
                yield Padding(line, (0, 0, 0, self.indent))
