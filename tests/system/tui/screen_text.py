"""The screen as the operator reads it, as plain text lines (what `App.export_screenshot`
renders, without the SVG), and the checks that no line runs into the screen's edge."""

from __future__ import annotations

import io

from rich.console import Console

WORD = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789")


def screen_lines(app) -> list[str]:
    """The current screen, one string per row, exactly `app.size` wide."""
    width, height = app.size
    console = Console(width=width, height=height, file=io.StringIO(), force_terminal=True,
                      color_system=None, record=True, legacy_windows=False, safe_box=False)
    console.print(app.screen._compositor.render_update(
        full=True, screen_stack=app._background_screens))
    lines = console.export_text(styles=False).split("\n")[:height]
    return [line.ljust(width) for line in lines]


def cut_at_the_edge(lines: list[str]) -> list[str]:
    """The rows whose text runs into the right edge mid-word: a letter or digit in the
    last column with another one before it (every container keeps a column of padding,
    so a word that reaches the edge was cut there)."""
    cut = []
    for row, line in enumerate(lines):
        if len(line) >= 2 and line[-1] in WORD and line[-2] in WORD:
            cut.append(f"row {row + 1}: {line.rstrip()!r}")
    return cut


def words_missing(text: str, lines: list[str]) -> list[str]:
    """The words of `text` (a widget's plain text) not found on screen, in order: wrapping
    must not lose characters (a word may be split only at its end of line)."""
    screen = " ".join(" ".join(line.split()) for line in lines)
    return [w for w in text.split() if w not in screen]
