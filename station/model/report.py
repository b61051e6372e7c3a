"""Plain-text summaries of calibrations and evaluations for the terminal (mm, deg, s)."""

from __future__ import annotations

import sys
from typing import TextIO

import numpy as np

from station.model.calibration import Calibration
from station.model.calibration_report import FindingKind, JsonDoc, RobustnessSummary
from station.model.choices import Prior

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
    if cal.report.outliers_kept:
        return "kept in the fit (--keep-outliers)"
    loss = cal.report.loss
    return "weighted out by the robust fit" if loss and loss.is_robust else "excluded"


def robustness_summary(cal: Calibration) -> RobustnessSummary:
    """The robust fit's outcome, read once for every front end: the flagged poses (the
    outliers, or those kept with --keep-outliers), their share, how the fit treated them,
    the blocks, the drift, and the warnings (each front end leaves out the kinds it says
    otherwise)."""
    report = cal.report
    flagged = list(cal.outliers) or list(report.outliers_kept or [])
    share = (report.outlier_share if report.outlier_share is not None
             else len(flagged) / max(cal.n_poses, 1))
    return RobustnessSummary(
        flagged=flagged, share=float(share), treatment=outlier_treatment(cal),
        loss=report.loss, blocks=list(report.outlier_blocks or []), drift=report.drift,
        warnings=list(report.warnings or []))


def robustness_text(cal: Calibration) -> list[str]:
    """The summary's lines for the terminal (`station identify`): outliers (1-based poses),
    drift, warnings."""
    summary = robustness_summary(cal)
    lines = []
    if cal.outliers:
        lines.append(f"{summary.treatment}: {len(cal.outliers)} outlier pose(s) "
                     f"({summary.share:.1%}), poses {[i + 1 for i in cal.outliers]} (1-based; "
                     f"CAL.json 'outliers' holds the 0-based rows)")
    if summary.drift:
        lines.append(f"drift: {summary.drift['message']}")
    lines += [f"warning: {w.text}" for w in summary.warnings
              if w.kind is not FindingKind.INADEQUATE]  # the adequacy line says it
    return lines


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
    prior = cal.report.prior or {}
    if cal.report.prior_kind is Prior.TOLERANCE:
        counts = cal.determined_counts()
        p(
            f"prior: tolerance (MAP), cable-length sigma {prior['length_sigma_mm']:.4f} mm "
            f"({prior.get('length_sigma_source', '')}); determined by the data "
            f"{counts['data']}, partly {counts['partly']}, by the prior {counts['prior']} "
            f"(gauge-fixed: {', '.join(prior.get('gauge_fixed', []))})"
        )
    elif cal.report.prior_kind is Prior.NONE:
        p("prior: none (unregularised least squares on the numerical base set)")
    scale = prior.get("scale") or {}
    final = cal.report.final
    if final is not None:
        for line in final_lines(final):
            p(line)
    elif scale.get("factors"):
        p("prior scale (chosen by the evidence): " + ", ".join(
            f"{g} x{v:.3g}" for g, v in scale["factors"].items()))
    terms = cal.report.terms
    if terms is not None:
        p(f"terms: {terms_line(terms)}")
    adequacy = cal.report.adequacy
    if adequacy:
        p(f"adequacy: {adequacy['message']}")
    for line in robustness_text(cal):
        p(line)
    if cal.report.prior_kind is Prior.TOLERANCE:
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


def final_lines(final: JsonDoc) -> list[str]:
    """The final fit's choice (`station.identify.candidates`): the prior scale and the
    discrepancy chosen, and why, in a few lines."""
    chosen = final["candidates"][final["chosen"]]
    factors = ", ".join(f"{g} x{v:.3g}" for g, v in chosen["factors"].items())
    physical = chosen.get("physical_rmse_mm")
    lines = [f"prior scale: {final['chosen']} ({factors}), chosen by the region-out "
             f"cross-validation (held-out tails of joints 1-3 against nominal: mean ratio "
             f"{chosen['region_out_mean_ratio']:.3f}, max {chosen['region_out_max_ratio']:.3f})"]
    others = [f"{label}: " + (f"beyond {', '.join(c['implausible'])}" if c["implausible"]
                              else f"mean ratio {c['region_out_mean_ratio']:.3f}")
              for label, c in final["candidates"].items() if label != final["chosen"]]
    if others:
        lines.append("  not chosen: " + "; ".join(others))
    amplitude = chosen["discrepancy_amplitude_mm"]
    if amplitude:
        lines.append(f"model discrepancy: {amplitude:.3f} mm (length scale "
                     f"{chosen['discrepancy_length_scale_deg']:.1f} deg) the physical model "
                     f"cannot explain, beside {chosen['discrepancy_noise_mm']:.4f} mm of noise; "
                     "kept apart from the parameters: added to predictions inside the "
                     "envelope, not compensated"
                     + ("" if physical is None else
                        f"; the physical model alone: in-sample RMSE {physical:.4f} mm"))
    return lines
