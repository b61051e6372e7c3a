"""The drift-check trend as a PNG: RMS length error of each check of a robot, in order,
with the watch and recalibrate thresholds it was judged by (matplotlib's Figure, drawn by
Agg: no pyplot, so no backend is chosen and no figure stays registered). Only `station
check --plot` imports this module, so matplotlib costs the other commands nothing."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from station.errors import StationError

COLOURS = {"ok": "#1e7b34", "watch": "#b26a00", "recalibrate": "#b42318"}


def plot_trend(checks: list[dict[str, Any]], path: Path) -> None:
    """One point per check (registry entries of kind "check"), oldest first."""
    fig = Figure(figsize=(7.5, 3.6), dpi=110)
    ax = fig.subplots()
    x = list(range(1, len(checks) + 1))
    rmse = [c["rmse_mm"] for c in checks]
    ax.plot(x, rmse, "-", color="#888888", lw=0.8)
    for k, c in zip(x, checks, strict=True):
        ax.plot(k, c["rmse_mm"], "o", color=COLOURS.get(c["verdict"], "#333333"), ms=6)
    for key, style in (("watch", "--"), ("recalibrate", ":")):
        levels = [c["detail"]["thresholds_mm"][key] for c in checks]
        ax.step(x, levels, where="mid", ls=style, color=COLOURS[key], lw=1.0,
                label=f"{key} threshold")
    ax.set_xticks(x, [c["recorded_utc"][:16].replace("T", "\n") for c in checks], fontsize=6.5)
    ax.set_ylabel("RMS length error, mm")
    serial = checks[0]["robot_serial"] if checks else ""
    ax.set_title(f"Drift checks of robot {serial or '(no serial)'} ({len(checks)})", fontsize=9)
    ax.grid(True, lw=0.3)
    ax.legend(fontsize=7)
    fig.tight_layout()
    try:
        fig.savefig(path)
    except OSError as exc:
        raise StationError(f"{path}: cannot write ({exc.strerror or exc})") from None
