"""The drift trend as a small text plot: one bar per check, oldest first, scaled to the
recalibrate threshold (a full bar is at or above it), coloured by the check's verdict."""

from __future__ import annotations

BARS = "▁▂▃▄▅▆▇█"
COLOURS = {"ok": "green", "watch": "yellow", "recalibrate": "red"}


def trend_bars(values_mm: list[float], verdicts: list[str], recalibrate_mm: float,
               width: int = 40) -> str:
    """Markup: the last `width` checks as bars, each 1/8 of the recalibrate threshold
    per step."""
    shown = list(zip(values_mm, verdicts, strict=True))[-width:]
    cells = []
    for value, verdict in shown:
        level = min(int(len(BARS) * value / recalibrate_mm), len(BARS) - 1) \
            if recalibrate_mm > 0 else len(BARS) - 1
        colour = COLOURS.get(verdict, "")
        cells.append(f"[{colour}]{BARS[max(level, 0)]}[/{colour}]" if colour else BARS[level])
    return "".join(cells)
