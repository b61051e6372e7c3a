"""Plain-text summaries of calibrations and evaluations for the terminal (mm, deg, s)."""

from __future__ import annotations

import sys
from typing import TextIO

import numpy as np

from station.model.calibration import Calibration

CONDITION_WARNING = 1e3


def metrics_table(rows: dict[str, dict[str, float] | None]) -> str:
    """Aligned table of {label: {rmse_mm, mean_abs_mm, max_mm}} (None rows skipped)."""
    lines = [f"{'':22s} {'RMSE mm':>9s} {'mean|e| mm':>11s} {'max mm':>9s}"]
    for label, m in rows.items():
        if m is not None:
            lines.append(
                f"{label:22s} {m['rmse_mm']:9.4f} {m['mean_abs_mm']:11.4f} {m['max_mm']:9.4f}"
            )
    return "\n".join(lines)


def outlier_treatment(cal: Calibration) -> str:
    """How the fit treated its outlier poses, in words (`station identify`, the TUI)."""
    if cal.extra.get("outliers_kept"):
        return "kept in the fit (--keep-outliers)"
    loss = (cal.extra.get("robust") or {}).get("loss", "")
    return "weighted out by the robust fit" if loss not in ("", "linear") else "excluded"


def terms_line(terms: dict) -> str:
    """The term families used and, for `auto`, the comparison behind them, in one line."""
    used = ", ".join(terms.get("families") or []) or "none"
    selection = terms.get("selection") or {}
    if selection.get("requested") != "auto":
        return f"{used} (as asked)"
    gains = [row for row in selection.get("comparison", []) if len(row["families"]) == 1]
    tried = "; ".join(f"+{row['families'][0]} " + ("too few poses" if row["gain"] is None
                                                    else f"{row['gain']:+.1f}")
                      for row in gains)
    return (f"{used} (auto: kept where the {selection.get('score', 'score')} rises by more "
            f"than {selection.get('threshold', 0):g}; first round {tried})")


def print_calibration(cal: Calibration, source: str = "", out: TextIO | None = None) -> None:
    """What `station identify` prints: figures, base set, outliers, warnings (to `out`,
    default the current sys.stdout, looked up at call time)."""
    out = sys.stdout if out is None else out
    p = lambda text="": print(text, file=out)  # noqa: E731
    p(f"{source}: {cal.n_poses} poses, method {cal.method}, model {cal.model}")
    p(
        metrics_table(
            {
                "before (nominal)": cal.metrics["before"],
                "after (in-sample)": cal.metrics["after"],
                "cross-validated": cal.metrics["cv"],
            }
        )
    )
    n_identified = int(np.sum(cal.identified))
    p(
        f"identified {n_identified} of {cal.identified.size} parameters, "
        f"condition number {cal.condition_number:.3g}, {cal.elapsed_s:.3f} s ({cal.message})"
    )
    prior = cal.extra.get("prior") or {}
    if prior.get("kind") == "tolerance":
        counts = cal.determined_counts()
        p(
            f"prior: tolerance (MAP), cable-length sigma {prior['length_sigma_mm']:.4f} mm "
            f"({prior.get('length_sigma_source', '')}); determined by the data "
            f"{counts['data']}, partly {counts['partly']}, by the prior {counts['prior']} "
            f"(gauge-fixed: {', '.join(prior.get('gauge_fixed', []))})"
        )
    elif prior.get("kind") == "none":
        p("prior: none (unregularised least squares on the numerical base set)")
    scale = prior.get("scale") or {}
    if scale.get("factors"):
        p("prior scale (chosen by the evidence): " + ", ".join(
            f"{g} x{v:.3g}" for g, v in scale["factors"].items()))
    terms = cal.extra.get("terms")
    if terms is not None:
        p(f"terms: {terms_line(terms)}")
    adequacy = cal.extra.get("adequacy")
    if adequacy:
        p(f"adequacy: {adequacy['message']}")
    if cal.outliers:
        share = cal.extra.get("outlier_share", 0)
        p(f"{outlier_treatment(cal)}: {len(cal.outliers)} outlier pose(s) ({share:.1%}), poses "
          f"{[i + 1 for i in cal.outliers]} (1-based; CAL.json 'outliers' holds the "
          f"0-based rows)")
    drift = cal.extra.get("drift")
    if drift:
        p(f"drift: {drift['message']}")
    for warning in cal.extra.get("warnings", []):
        if adequacy and warning == adequacy.get("message"):
            continue  # said above
        p(f"warning: {warning}")
    if prior.get("kind") == "tolerance":
        rest = cal.determined_counts()["prior"]
        if rest:
            p(
                f"note: {rest} parameters rest on the prior (the poses say little about them): "
                "the calibration is trustworthy inside the measured workspace (its envelope) "
                "only"
            )
    elif cal.condition_number > CONDITION_WARNING:
        p(
            f"warning: condition number {cal.condition_number:.3g} > {CONDITION_WARNING:.0f}: the "
            "poses determine individual parameters poorly (see their sigma); the calibration is "
            "trustworthy inside the measured workspace only"
        )
