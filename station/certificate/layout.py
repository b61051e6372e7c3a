"""A small page-layout helper on top of matplotlib: A4 pages measured in mm from the top
left, with text, rules, boxes and simple tables, for the certificate PDF.

matplotlib's figure coordinates run 0..1 from the bottom left; everything here converts
from mm so the page code reads like a drawing of the page. Text is set in the PDF's
standard fonts (Helvetica, Courier; `pdf.render_pdf`), so the PDF's text can be
selected, searched and extracted.
"""

from __future__ import annotations

import textwrap
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import matplotlib
from matplotlib import font_manager
from matplotlib.artist import Artist
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Rectangle

PAGE_W_MM = 210.0
PAGE_H_MM = 297.0
LEFT_MM = 18.0
RIGHT_MM = 192.0
MM_PER_IN = 25.4
PT_TO_MM = 25.4 / 72.0
# Mean advance of a Helvetica character, as a fraction of the font size (for wrapping;
# digits are 0.556, lower case about 0.5, so this errs towards shorter lines; Courier 0.6).
CHAR_WIDTH_EM = {"sans-serif": 0.56, "monospace": 0.61}

INK = "#111111"
GREY = "#666666"
RULE = "#444444"
SHADE = "#e6e9ef"
ZEBRA = "#f5f6f8"


@cache
def core_font_file(family: str, weight: str, style: str) -> str:
    """The standard PDF font's AFM file for a family, weight and style, looked up once.

    matplotlib caches its font lookup per size as well, and each miss scores every font it
    knows; a page's text comes in a dozen sizes but only a few faces, so the page text
    names its face by file and the lookup is done once per face (under the certificate's
    rc settings, `pdf.render_pdf`).
    """
    core_fonts = Path(matplotlib.get_data_path()) / "fonts" / "pdfcorefonts"
    prop = font_manager.FontProperties(family=family, weight=weight, style=style)
    return str(font_manager.findfont(prop, fontext="afm", directory=core_fonts))


@dataclass(frozen=True)
class Column:
    title: str
    width_mm: float
    align: str = "left"  # left | right | center
    family: str = "sans-serif"


class TextRun(Artist):
    """A page's text: single-line strings, each at a baseline point in figure coordinates,
    aligned left, right or centre, drawn straight through the renderer.

    matplotlib's `Text` lays out every string for rotation, several lines, wrapping and
    mathtext, and measures it twice over; a page of a thousand table cells needs none of
    that, only the string's width for right and centred cells. Drawn by the PDF backend
    as text (selectable, extractable) in the standard font each item names by file.
    """

    zorder = 3  # above the rules and shading, as Text is

    def __init__(self) -> None:
        super().__init__()
        self.items: list[tuple[float, float, str, font_manager.FontProperties, str, str]] = []

    def add(self, x: float, y: float, s: str, prop: font_manager.FontProperties, ha: str,
            color: str) -> None:
        self.items.append((x, y, s, prop, ha, color))
        self.stale = True

    def draw(self, renderer) -> None:
        if not self.get_visible() or not self.items:
            return
        to_display = self.figure.transFigure  # type: ignore[union-attr]
        gc = renderer.new_gc()
        for x, y, s, prop, ha, color in self.items:
            px, py = to_display.transform((x, y))
            if ha != "left":
                width, _, _ = renderer.get_text_width_height_descent(s, prop, ismath=False)
                px -= width if ha == "right" else width / 2.0
            gc.set_foreground(color)
            renderer.draw_text(gc, px, py, s, prop, 0.0)
        gc.restore()
        self.stale = False


class Page:
    """One A4 page of drawing primitives; `y` is the cursor a `Document` keeps for it."""

    def __init__(self) -> None:
        self.fig = Figure(figsize=(PAGE_W_MM / MM_PER_IN, PAGE_H_MM / MM_PER_IN))
        self.words = self.fig.add_artist(TextRun())
        self.y = 0.0

    @property
    def has_content(self) -> bool:
        """Anything drawn on the page (its TextRun is always there, empty or not)."""
        return bool(self.words.items) or len(self.fig.artists) > 1 or bool(self.fig.axes)

    # ----------------------------------------------------------------- primitives
    @staticmethod
    def fx(x_mm: float) -> float:
        return x_mm / PAGE_W_MM

    @staticmethod
    def fy(y_mm: float) -> float:
        return 1.0 - y_mm / PAGE_H_MM

    def text(
        self,
        x_mm: float,
        y_mm: float,
        s: str,
        size: float = 8.5,
        weight: str = "normal",
        family: str = "sans-serif",
        ha: str = "left",
        color: str = INK,
        style: str = "normal",
    ) -> None:
        """One line of text with its baseline at y_mm."""
        prop = font_manager.FontProperties(fname=core_font_file(family, weight, style),
                                           size=size)
        self.words.add(self.fx(x_mm), self.fy(y_mm), s, prop, ha, color)

    def hline(
        self, y_mm: float, x0: float = LEFT_MM, x1: float = RIGHT_MM, lw: float = 0.6, color=RULE
    ) -> None:
        self.fig.add_artist(
            Line2D(
                [self.fx(x0), self.fx(x1)],
                [self.fy(y_mm), self.fy(y_mm)],
                transform=self.fig.transFigure,
                linewidth=lw,
                color=color,
            )
        )

    def rect(
        self,
        x_mm: float,
        y_mm: float,
        w_mm: float,
        h_mm: float,
        fill: str | None = None,
        edge: str | None = RULE,
        lw: float = 0.6,
    ) -> None:
        """Rectangle with its top left corner at (x_mm, y_mm)."""
        self.fig.add_artist(
            Rectangle(
                (self.fx(x_mm), self.fy(y_mm + h_mm)),
                w_mm / PAGE_W_MM,
                h_mm / PAGE_H_MM,
                transform=self.fig.transFigure,
                facecolor=fill or "none",
                edgecolor=edge or "none",
                linewidth=lw,
            )
        )

    def axes(self, x_mm: float, y_mm: float, w_mm: float, h_mm: float):
        """A matplotlib Axes occupying the given box (top left corner, size)."""
        return self.fig.add_axes(
            (self.fx(x_mm), self.fy(y_mm + h_mm), w_mm / PAGE_W_MM, h_mm / PAGE_H_MM)
        )


TOP_MM = 29.0  # first line of content, below the page header
BOTTOM_MM = 276.0  # last line of content, above the page footer
ASCENT = 0.76  # baseline below the top of a line, as a fraction of the font size
LEADING = 1.38  # line pitch as a multiple of the font size


def line_mm(size: float, leading: float = LEADING) -> float:
    return size * PT_TO_MM * leading


class Document:
    """Pages of flowing content: each block asks for the room it needs (`ensure`) and
    continues on a new page when the current one is full. `y` is the cursor (mm from the
    top) on the current page, at the top of the next line."""

    def __init__(self) -> None:
        self.pages: list[Page] = []
        self.new_page()

    @property
    def page(self) -> Page:
        return self.pages[-1]

    @property
    def y(self) -> float:
        return self.page.y

    @y.setter
    def y(self, value: float) -> None:
        self.page.y = value

    def new_page(self) -> Page:
        page = Page()
        page.y = TOP_MM
        self.pages.append(page)
        return page

    def ensure(self, room_mm: float) -> None:
        """Start a new page unless `room_mm` fits below the cursor."""
        if self.y + room_mm > BOTTOM_MM and self.y > TOP_MM:
            self.new_page()

    def line(self, x_mm: float, s: str, size: float, **style) -> None:
        """One line of text at the cursor; the cursor moves down one line."""
        self.ensure(line_mm(size, style.pop("leading", LEADING)))
        self.page.text(x_mm, self.y + size * PT_TO_MM * ASCENT, s, size=size, **style)
        self.y += line_mm(size)

    def section(self, title: str, keep_mm: float = 25.0) -> None:
        """A section heading; kept on one page with at least `keep_mm` of what follows."""
        if self.y > TOP_MM:
            self.y += 4.0
        self.ensure(9.0 + keep_mm)
        self.page.text(LEFT_MM, self.y + 3.8, title, size=10.5, weight="bold")
        self.page.hline(self.y + 5.3, lw=0.8)
        self.y += 8.0

    def paragraph(
        self,
        s: str,
        size: float = 8.0,
        x_mm: float = LEFT_MM,
        width_mm: float | None = None,
        color: str = INK,
        style: str = "normal",
        weight: str = "normal",
        after_mm: float = 1.0,
    ) -> None:
        """Wrapped text at the cursor; the cursor moves below it."""
        width_mm = (RIGHT_MM - x_mm) if width_mm is None else width_mm
        for text in wrap(s, width_mm, size):
            self.line(x_mm, text, size, color=color, style=style, weight=weight)
        self.y += after_mm

    def fields(
        self,
        rows: Sequence[tuple[str, str]],
        label_mm: float = 40.0,
        size: float = 8.3,
        value_family: str = "sans-serif",
    ) -> None:
        """Label / value rows (values wrapped) at the cursor; a row is never split."""
        pitch = line_mm(size)
        for label, value in rows:
            lines = wrap(value, RIGHT_MM - LEFT_MM - label_mm, size, value_family) or ["-"]
            self.ensure(pitch * len(lines))
            baseline = self.y + size * PT_TO_MM * ASCENT
            self.page.text(LEFT_MM, baseline, label, size=size, color=GREY)
            for k, text in enumerate(lines):
                self.page.text(LEFT_MM + label_mm, baseline + k * pitch, text, size=size,
                               family=value_family)
            self.y += pitch * len(lines) + 0.5

    def table(
        self,
        columns: Sequence[Column],
        rows: Sequence[Sequence[str]],
        size: float = 8.0,
        row_mm: float = 4.6,
        x_mm: float = LEFT_MM,
        bold_rows: Sequence[int] = (),
        color_rows: dict[int, str] | None = None,
        new_pages: bool = True,
    ) -> None:
        """A ruled table with a shaded header row; continues (header repeated) on the next
        page when it does not fit, unless new_pages is False."""
        width = sum(c.width_mm for c in columns)

        def header() -> None:
            self.page.rect(x_mm, self.y, width, row_mm, fill=SHADE, edge=None)
            self._row(columns, [c.title for c in columns], x_mm, size, row_mm, weight="bold")
            self.page.hline(self.y, x_mm, x_mm + width, lw=0.8)

        if new_pages:
            self.ensure(row_mm * min(len(rows) + 1, 4))
        header()
        for i, row in enumerate(rows):
            if new_pages and self.y + row_mm > BOTTOM_MM:
                self.page.hline(self.y, x_mm, x_mm + width, lw=0.8)
                self.new_page()
                header()
            if i % 2:
                self.page.rect(x_mm, self.y, width, row_mm, fill=ZEBRA, edge=None)
            weight = "bold" if i in bold_rows else "normal"
            color = (color_rows or {}).get(i, INK)
            self._row(columns, row, x_mm, size, row_mm, weight=weight, color=color)
        self.page.hline(self.y, x_mm, x_mm + width, lw=0.8)
        self.y += 2.0

    def _row(self, columns, cells, x_mm, size, row_mm, weight="normal", color=INK) -> None:
        pad = 1.5
        baseline = self.y + row_mm * 0.5 + size * PT_TO_MM * 0.35
        x = x_mm
        for column, cell in zip(columns, cells, strict=True):
            if column.align == "right":
                tx, ha = x + column.width_mm - pad, "right"
            elif column.align == "center":
                tx, ha = x + column.width_mm / 2, "center"
            else:
                tx, ha = x + pad, "left"
            self.page.text(tx, baseline, cell, size=size, weight=weight, family=column.family,
                           ha=ha, color=color)
            x += column.width_mm
        self.y += row_mm


def wrap(s: str, width_mm: float, size: float, family: str = "sans-serif") -> list[str]:
    """Lines of `s` that fit `width_mm` at font size `size` pt (approximate metrics)."""
    char_mm = size * PT_TO_MM * CHAR_WIDTH_EM[family]
    chars = max(8, int(width_mm / char_mm))
    out: list[str] = []
    for part in s.split("\n"):
        out.extend(textwrap.wrap(part, chars, break_on_hyphens=False) or [""])
    return out
