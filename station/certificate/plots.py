"""The certificate's plots, each drawn into an Axes the page layout provides.

- residuals per pose: cable-length residual (predicted - measured, mm) of every session pose
  before (nominal kinematics) and after calibration, with the cross-validated residual and
  the excluded outliers marked;
- histogram of the before and after residuals on common bins;
- joint-space coverage: per joint, the distribution of the poses inside the joint limits;
- the validity envelope: per joint, the measured range and its margin inside the limits;
- a validation session's errors per pose, uncompensated and compensated.

All data come from the certificate dict, except the joint angles (from the session).
"""

from __future__ import annotations

from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.ticker import MaxNLocator

BEFORE = "#d9822b"
AFTER = "#1f5fa8"
CV = "#5aa05a"
OUTLIER = "#c0392b"


def _style(ax: Axes, size: float = 7.0) -> None:
    ax.tick_params(labelsize=size, length=2.5, width=0.6)
    for spine in ax.spines.values():
        spine.set_linewidth(0.6)
    ax.grid(True, linewidth=0.3, color="#cccccc")
    ax.set_axisbelow(True)


def _array(values: list[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], float)


def residuals_per_pose(ax: Axes, cert: dict[str, Any]) -> None:
    """The y range follows the poses used in the fit; an outlier beyond it is drawn at the
    edge as a triangle with its value, so one bad pose does not flatten the plot."""
    res = cert["results"]["residuals_mm"]
    before, after, cv = _array(res["before"]), _array(res["after"]), _array(res["cv"])
    metrics = cert["results"]["metrics"]
    rows = np.arange(before.size)
    outliers = np.array([o["row"] for o in cert["provenance"]["outliers"]], int)
    inlier = np.ones(before.size, bool)
    inlier[outliers] = False
    shown = np.concatenate([before[inlier], after[inlier], cv[inlier]])
    shown = shown[np.isfinite(shown)]
    low, high = (float(shown.min()), float(shown.max())) if shown.size else (-1.0, 1.0)
    pad = max(high - low, 1e-3)
    low, high = low - 0.10 * pad, high + 0.45 * pad  # head room for the legend
    clip = lambda v: np.clip(v, low + 0.02 * pad, high - 0.02 * pad)  # noqa: E731
    ax.axhline(0.0, color="#888888", linewidth=0.6)
    ax.plot(rows[inlier], before[inlier], "o", ms=2.6, color=BEFORE,
            label=f"before (nominal), RMSE {metrics['before']['rmse_mm']:.4f} mm")
    if np.any(np.isfinite(cv)):
        ax.plot(rows, cv, "x", ms=2.6, mew=0.7, color=CV,
                label=f"cross-validated, RMSE {metrics['cv']['rmse_mm']:.4f} mm")
    ax.plot(rows[inlier], after[inlier], "s", ms=2.2, color=AFTER,
            label=f"after (in-sample), RMSE {metrics['after']['rmse_mm']:.4f} mm")
    if outliers.size:
        y = clip(after[outliers])
        ax.plot(outliers, y, "D", ms=4.5, mfc="none", mew=0.9, color=OUTLIER,
                label="outlier, excluded from the fit (value printed)")
        for row, value, at in zip(outliers, after[outliers], y, strict=True):
            ax.annotate(f"{value:.4f}", (row, at), xytext=(4, 0), textcoords="offset points",
                        fontsize=6, color=OUTLIER, va="center")
    ax.set_ylim(low, high)
    ax.set_xlim(-1, max(1, before.size))
    ax.set_xlabel("pose (session row)", fontsize=7.5)
    ax.set_ylabel("residual, mm", fontsize=7.5)
    ax.set_title("Cable-length residual per pose (predicted - measured)", fontsize=8.5)
    ax.legend(fontsize=6.5, loc="upper right", framealpha=0.9, ncol=2)
    _style(ax)


def residual_histogram(ax: Axes, cert: dict[str, Any]) -> None:
    """Before and after on common bins, over the poses used in the fit."""
    res = cert["results"]["residuals_mm"]
    before, after = _array(res["before"]), _array(res["after"])
    outliers = [o["row"] for o in cert["provenance"]["outliers"]]
    before, after = np.delete(before, outliers), np.delete(after, outliers)
    values = np.concatenate([before, after])
    values = values[np.isfinite(values)]
    span = max(float(np.max(np.abs(values))), 1e-3) if values.size else 1.0
    bins = np.linspace(-span, span, 41)
    # stepfilled: one outline per histogram, not a patch per bar (a fraction of the time)
    ax.hist(before, bins=bins, color=BEFORE, alpha=0.55, label="before (nominal)",
            histtype="stepfilled")
    ax.hist(after, bins=bins, color=AFTER, alpha=0.75, label="after (calibrated)",
            histtype="stepfilled")
    ax.set_xlabel("residual, mm", fontsize=7.5)
    ax.set_ylabel("poses", fontsize=7.5)
    note = f" ({len(outliers)} outlier(s) excluded)" if outliers else ""
    ax.set_title(f"Histogram of the residuals{note}", fontsize=8.5)
    ax.legend(fontsize=6.5, loc="upper right")
    _style(ax)


def joint_coverage(ax: Axes, joints_deg: np.ndarray, coverage: list[dict[str, Any]]) -> None:
    """Every joint in one plot, a row each: the histogram of the poses' angles over the
    joint's limit range (as percent of that range, 30 bins; bar heights scaled to the
    row), the covered interval shaded, and its range in degrees beside it."""
    bins_pct = np.linspace(0.0, 100.0, 31)
    rows = np.arange(len(coverage))[::-1]
    for row, (index, item) in zip(rows, enumerate(coverage), strict=True):
        lo, hi = item["limit_min_deg"], item["limit_max_deg"]
        span = (hi - lo) or 1.0
        pct = lambda v, lo=lo, span=span: 100.0 * (v - lo) / span  # noqa: E731
        ax.fill_between([pct(item["min_deg"]), pct(item["max_deg"])], row, row + 0.9,
                        color=AFTER, alpha=0.12, linewidth=0)
        counts, _ = np.histogram(pct(joints_deg[:, index]), bins=bins_pct)
        ax.stairs(row + 0.85 * counts / max(int(counts.max()), 1), bins_pct, baseline=row,
                  fill=True, color=AFTER, alpha=0.85)
        ax.text(101.0, row + 0.45,
                f"{item['min_deg']:.2f} .. {item['max_deg']:.2f} deg, "
                f"{item['coverage_percent']:.1f} % of range", va="center", fontsize=6.3)
    ax.set_yticks(rows + 0.45, [c["joint"] for c in coverage])
    ax.set_xlim(0.0, 135.0)
    ax.set_ylim(-0.15, len(coverage))
    ax.set_xticks([0, 25, 50, 75, 100])
    ax.set_xlabel("angle in the joint's limit range, % (histogram of the poses)", fontsize=6.8)
    ax.set_title("Joint-space coverage of the poses (axis: joint limits)", fontsize=8.5)
    _style(ax, size=6.3)


def envelope(ax: Axes, cert: dict[str, Any]) -> None:
    """The validity envelope: per joint, the joint limits (grey), the measured range (blue)
    and its margin (light blue), as percent of each joint's limit range."""
    limits = {c["joint"]: (c["limit_min_deg"], c["limit_max_deg"])
              for c in cert["provenance"]["joint_coverage"]}
    joints = cert["envelope"]["joints"]
    for row, item in enumerate(joints):
        lo, hi = limits[item["joint"]]
        span = (hi - lo) or 1.0
        pct = lambda v, lo=lo, span=span: 100.0 * (v - lo) / span  # noqa: E731
        y = len(joints) - 1 - row
        ax.barh(y, 100.0, left=0.0, height=0.6, color="#e6e6e6")
        m = item["margin_deg"]
        ax.barh(y, pct(item["max_deg"] + m) - pct(item["min_deg"] - m),
                left=pct(item["min_deg"] - m), height=0.6, color=AFTER, alpha=0.25)
        ax.barh(y, pct(item["max_deg"]) - pct(item["min_deg"]), left=pct(item["min_deg"]),
                height=0.6, color=AFTER, alpha=0.85)
        ax.text(101.0, y, f"{item['min_deg']:.2f} .. {item['max_deg']:.2f} deg", va="center",
                fontsize=6.3)
    ax.set_yticks(range(len(joints)), [c["joint"] for c in reversed(joints)])
    ax.set_xlim(0.0, 125.0)
    ax.set_xticks([0, 25, 50, 75, 100])
    ax.set_xlabel("position in the joint's limit range, %", fontsize=6.8)
    ax.set_title("Validity envelope: measured joint ranges (dark) with margin (light)",
                 fontsize=8.0)
    _style(ax, size=6.3)


def errors_per_pose(ax: Axes, section: dict[str, Any]) -> None:
    """Both passes' errors per validation pose (certificate.json's `validation`), mm."""
    for which, colour, marker in (("uncompensated", BEFORE, "o"),
                                  ("compensated", AFTER, "s")):
        values = np.array([np.nan if v is None else v for v in section["errors_mm"][which]])
        rmse = section[which]["rmse_mm"]
        ax.plot(np.arange(1, values.size + 1), values, marker, color=colour, markersize=3,
                label=f"{which} (RMSE {rmse:.4f} mm)")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.axhline(0.0, color="#555555", linewidth=0.6)
    ax.set_xlabel("validation pose", fontsize=7)
    ax.set_ylabel("measured - expected, mm", fontsize=7)
    ax.legend(fontsize=6.5, loc="best", frameon=False)
    _style(ax)
