"""The screen as the operator reads it, as plain text lines (what `App.export_screenshot`
renders, without the SVG), and the checks that nothing on it is cut by an edge:

- `cut_at_the_edge`: a row whose text runs into the screen's right edge, or into a
  scrollbar, mid-word (every container keeps a column of padding, so a word that reaches
  the edge or touches a scrollbar was cut there; a dialog's border, a long run of block
  characters over the screen below it, is not a scrollbar);
- `clipped_widgets`: a widget laid out wider than the room its container gives it (a
  label pushed past the edge of its row, a table whose columns do not fit and scroll
  sideways): its text is cut at the container's edge even where the row ends in blanks.
"""

from __future__ import annotations

import io

from rich.console import Console
from textual.widgets import DataTable

WORD = set("abcdefghijklmnopqrstuvwxyzABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789")
SCROLLBAR = set("▁▂▃▄▅▆▇█▊▋▌▍▎▏▐▔")
SCROLLBAR_WIDTH = 2  # at most (textual's default); a longer run of blocks is a border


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
    """The rows whose text runs into the right edge, or into a scrollbar, mid-word."""
    cut = []
    for row, line in enumerate(lines):
        text = line.rstrip()
        if not text:
            continue
        end = len(text.rstrip("".join(SCROLLBAR)))
        if 0 < len(text) - end <= SCROLLBAR_WIDTH:  # text right against a scrollbar: cut
            touching = end > 0 and text[end - 1] in WORD
        else:
            touching = end == len(line) and len(text) >= 2 and text[-2] in WORD \
                and text[-1] in WORD
        if touching:
            cut.append(f"row {row + 1}: {line.rstrip()!r}")
    return cut


def clipped_widgets(app) -> list[str]:
    """Widgets whose content does not fit the room they are shown in (see the module
    docstring); each named with its region."""
    found = []
    screen = app.screen
    for widget in screen.walk_children(with_self=False):
        if not widget.display or not widget.visible or widget.region.area == 0:
            continue
        if isinstance(widget, DataTable) and widget.row_count:
            room = widget.scrollable_content_region.width
            if widget.virtual_size.width > room:
                found.append(f"{widget!r}: its columns take {widget.virtual_size.width} of "
                             f"{room} columns")
            continue
        parent = widget.parent
        if parent is None or parent is screen or not hasattr(parent, "content_region"):
            continue
        room = parent.scrollable_content_region
        if widget.region.right > room.right and not parent.allow_horizontal_scroll:
            found.append(f"{widget!r} at {widget.region} runs past its container's edge "
                         f"(column {room.right})")
    return found


def words_missing(text: str, lines: list[str]) -> list[str]:
    """The words of `text` (a widget's plain text) not found on screen, in order: wrapping
    must not lose characters (a word may be split only at its end of line)."""
    screen = " ".join(" ".join(line.split()) for line in lines)
    return [w for w in text.split() if w not in screen]
