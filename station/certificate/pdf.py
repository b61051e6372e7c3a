"""certificate.pdf: the certificate dict rendered as a signed-document style A4 PDF.

Content flows over the pages (a block that does not fit starts a new one): title block,
the verdict with its rules and which held (first page), 1 item calibrated, 2 measurement
data, 3 results with their uncertainty; 5 method, 6 parameter table with notes; 7 plots
(residual per pose, histogram, joint coverage) on a page of their own; 8 outliers and
skipped poses, 9 joint coverage and the validity envelope (words and a figure), 10
remarks, 11 signature lines; annex A, the residual of every pose. Every page has the
certificate number and "page n of N".

Every figure is printed with `figures.format_figure`, the same rule that rounded it in the
JSON, so the PDF's text contains the JSON's figures verbatim. Rendered with matplotlib's
PdfPages (already a dependency): no other PDF library.
"""

from __future__ import annotations

import datetime as dt
import logging
from pathlib import Path
from typing import Any

import matplotlib
import numpy as np
from matplotlib.backends.backend_pdf import PdfPages

from station.certificate import plots, robustness
from station.certificate.figures import L, P, format_figure
from station.certificate.layout import (
    GREY,
    INK,
    LEFT_MM,
    RIGHT_MM,
    SHADE,
    Column,
    Document,
    Page,
    wrap,
)
from station.certificate.verdict import advice, outcome_text, shown_detail

CONDITION_WARNING = 1e3
ANNEX_ROWS_PER_COLUMN = 62
ANNEX_COLUMNS = 3
MAX_LISTED = 40  # outliers / skipped poses listed; the JSON has all of them
PASS_COLOUR = "#1e7b34"
FAIL_COLOUR = "#b42318"
INCOMPLETE_COLOUR = "#b26a00"
NOT_GIVEN = "not given"


def verdict_colour(verdict: str) -> str:
    return {"PASS": PASS_COLOUR, "FAIL": FAIL_COLOUR}.get(verdict, INCOMPLETE_COLOUR)


def _or_not_given(text: str, unit: str = "") -> str:
    return f"{text}{unit}" if text else NOT_GIVEN


def _or_dash(text: str) -> str:
    return text if text else "-"


def register_map_text(register_map: dict[str, Any]) -> str:
    """A register map (nested mapping) as one line: name, then section.key=value pairs."""
    if not register_map:
        return "-"
    name = ""
    parts = []
    for section, content in register_map.items():
        if isinstance(content, dict):
            for key, value in content.items():
                if section == "device" and key == "name":
                    name = str(value)
                elif not (section == "device" and key == "description"):
                    parts.append(f"{section}.{key}={value}")
        else:
            parts.append(f"{section}={content}")
    return (f"{name}: " if name else "") + ", ".join(parts)


def _time_span_text(span: dict[str, Any]) -> str:
    if not span["start_utc"]:
        return "not recorded (the poses carry no timestamps, e.g. imported from a CSV)"
    return (
        f"{span['start_utc']} .. {span['end_utc']} "
        f"({format_figure(span['duration_s'], 'duration_s')} s)"
    )


def _frame(page: Page, cert: dict[str, Any], number: int, total: int) -> None:
    """Header and footer common to every page."""
    page.text(LEFT_MM, 14.0, "CALIBRATION CERTIFICATE", size=15, weight="bold")
    page.text(LEFT_MM, 19.5, "Robot kinematic calibration with a drawstring cable sensor",
              size=8, color=GREY)
    page.text(RIGHT_MM, 13.0, f"Certificate no. {cert['certificate_id']}", size=8.5,
              weight="bold", ha="right")
    page.text(RIGHT_MM, 17.0, f"Date of issue {cert['date']}", size=8, ha="right")
    page.text(RIGHT_MM, 21.0, f"Page {number} of {total}", size=8, ha="right")
    page.hline(23.5, lw=1.2)
    page.hline(281.0, lw=0.6)
    page.text(LEFT_MM, 285.0,
              "This certificate may only be reproduced in full. Check it against its session "
              "file with: station verify certificate.json SESSION.h5", size=6.5, color=GREY)
    page.text(LEFT_MM, 288.5, f"Session SHA-256 {cert['provenance']['session_sha256']}",
              size=6.5, color=GREY, family="monospace")
    page.text(RIGHT_MM, 288.5, f"station {cert['station_version']}", size=6.5, color=GREY,
              ha="right")


def _title_block(doc: Document, cert: dict[str, Any]) -> None:
    ident, prov, acc = cert["identity"], cert["provenance"], cert["acceptance"]
    robot = ident["robot"]
    span = prov["time_span"]
    measured = span["start_utc"][:10] if span["start_utc"] else "not recorded"
    if span["end_utc"] and span["end_utc"][:10] != measured:
        measured += f" .. {span['end_utc'][:10]}"
    cells = [
        ("Certificate number", cert["certificate_id"]),
        ("Date of issue", cert["date"]),
        ("Result", acc["verdict"]),
        ("Item calibrated", f"{_or_dash(robot['model'])}, serial {_or_dash(robot['serial'])}"),
        ("Date of measurement", measured),
        ("Operator", _or_dash(ident["operator"]) + (
            " (added at certification, not recorded in the session)"
            if ident.get("operator_added_at_certification") else "")),
    ]
    page = doc.page
    top = doc.y + 1.0
    width = (RIGHT_MM - LEFT_MM) / 3
    height = 13.0
    for k, (label, value) in enumerate(cells):
        x = LEFT_MM + (k % 3) * width
        y = top + (k // 3) * height
        page.rect(x, y, width, height, fill=SHADE if label == "Result" else None)
        page.text(x + 2.0, y + 3.8, label, size=6.8, color=GREY)
        colour = INK
        if label == "Result":
            colour = verdict_colour(value)
        size = 9.5
        lines = wrap(value, width - 4, size)
        if len(lines) > 1:
            size = 7.8
            lines = wrap(value, width - 4, size)[:2]
        for j, text in enumerate(lines):
            page.text(x + 2.0, y + 8.3 + j * 3.4, text, size=size, weight="bold", color=colour)
    doc.y = top + 2 * height + 1.0


def _identity(doc: Document, cert: dict[str, Any]) -> None:
    ident, res = cert["identity"], cert["results"]
    robot, sensor, indicator = ident["robot"], ident["sensor"], ident["indicator"]
    doc.section("1  Item calibrated and measuring equipment")
    doc.fields([
        ("Robot", f"{_or_dash(robot['model'])}, serial {_or_dash(robot['serial'])}"),
        ("Controller",
         f"{_or_dash(robot['controller'])}, RobotWare {_or_dash(robot['robotware'])}"),
        ("Kinematic model", f"{res['robot_model']} nominal DH "
                            f"(robot definition '{cert['method']['settings']['robot']}')"),
        ("Drawstring sensor",
         f"{_or_dash(sensor['model'])}, serial {_or_dash(sensor['serial'])}"),
        ("Sensor accuracy", f"limit of error +/- {_or_not_given(sensor['accuracy_mm'], ' mm')}, "
                            f"readout resolution {_or_not_given(sensor['resolution_mm'], ' mm')}"),
        ("Sensor calibration", f"reference {_or_not_given(sensor['calibration_ref'])}, due "
                               f"{_or_not_given(sensor['calibration_due'])}"),
        ("Ambient temperature",
         _or_not_given(ident["environment"]["ambient_temperature_c"], " degC")),
        ("Indicator",
         f"{_or_dash(indicator['model'])}, serial {_or_dash(indicator['serial'])}"),
        ("Register map", register_map_text(indicator["register_map"])),
        ("Calibration station", f"station {cert['station_version']}"),
    ])


def _measurement(doc: Document, cert: dict[str, Any]) -> None:
    prov = cert["provenance"]
    doc.section("2  Measurement data")
    complete = "complete" if prov["session_complete"] else "INCOMPLETE"
    rows = [
        ("Session file", f"{prov['session_file']} ({prov['session_size_bytes']} bytes, format "
                         f"v{prov['session_format_version']}, {complete}, created "
                         f"{prov['session_created_utc']})"),
        ("Session SHA-256", prov["session_sha256"]),
    ]
    if prov["source"]:
        src = prov["source"]
        rows.append(("Source", f"{src['kind']} of {src['file']}, SHA-256 {src['sha256']}"))
    missing = prov["missing_plan_indices"]
    rows += [
        ("Poses", f"{prov['n_poses']} stored of {prov['n_planned']} planned"
                  + (f"; {len(missing)} plan pose(s) never stored" if missing else "")),
        ("Time span", _time_span_text(prov["time_span"])),
        ("Pose flags", ", ".join(f"{k} {v}" for k, v in prov["flags"].items()) or "none"),
        ("Outliers", f"{len(prov['outliers'])} excluded from the fit (section 8)"
                     if prov["outliers"] else "none"),
        ("Skipped poses", (f"{len(prov['skipped'])} given up (section 8)"
                           if prov["skipped"] else "none given up")
         + (f"; {len(prov['skipped_then_collected'])} skipped, then collected after a resume"
            if prov["skipped_then_collected"] else "")),
        ("Rejected attempts", f"{len(prov['rejected_attempts'])} failed their checks and were "
                              "retaken or skipped (section 8)"
                              if prov["rejected_attempts"] else "none"),
        ("Event log", ", ".join(f"{k} {v}" for k, v in prov["event_counts"].items()) or "empty"),
    ]
    doc.fields(rows)


def _results(doc: Document, cert: dict[str, Any]) -> None:
    res = cert["results"]
    doc.section("3  Results: cable-length residuals, mm", keep_mm=45)
    m = res["metrics"]
    n_used = str(res["n_poses_used"])
    folds = cert["method"]["settings"]["cv_folds"]
    doc.table(
        [Column("", 74), Column("RMSE", 25, "right"), Column("mean |e|", 25, "right"),
         Column("max |e|", 25, "right"), Column("poses", 25, "right")],
        [
            ["before: nominal kinematics", L(m["before"]["rmse_mm"]),
             L(m["before"]["mean_abs_mm"]), L(m["before"]["max_mm"]), n_used],
            ["after: calibrated, in-sample", L(m["after"]["rmse_mm"]),
             L(m["after"]["mean_abs_mm"]), L(m["after"]["max_mm"]), n_used],
            [f"cross-validated ({folds}-fold)", L(m["cv"]["rmse_mm"]),
             L(m["cv"]["mean_abs_mm"]), L(m["cv"]["max_mm"]), n_used],
        ],
        bold_rows=(2,),
    )
    doc.y += 1.0
    anchor = res["anchor_mm"]
    sigma = ", ".join(L(s) for s in anchor["sigma"])
    doc.fields([
        ("Cable anchor P0", f"x {L(anchor['position'][0])}, y {L(anchor['position'][1])}, "
                            f"z {L(anchor['position'][2])} mm (robot base frame); "
                            f"sigma {sigma} mm"),
        ("Cable zero l0", f"{L(res['cable_zero_mm']['value'])} mm, "
                          f"sigma {L(res['cable_zero_mm']['sigma'])} mm"),
        ("Cable hook", "x {}, y {}, z {} mm (flange frame)".format(*map(L, res["hook_mm"]))),
    ])
    doc.paragraph(
        "Residual = predicted - measured cable length. mean |e| is the mean absolute residual "
        "(reported as 'Std' in Li, Li & Luo). Before and after figures are over the poses used "
        "in the fit (outliers excluded); the cross-validated figures predict each pose with "
        "parameters fitted without it.", size=7, color=GREY)


def _verdict(doc: Document, cert: dict[str, Any]) -> None:
    """The verdict, the rules it rests on and which of them held (on the first page)."""
    acc = cert["acceptance"]
    doc.section("Verdict", keep_mm=40)
    colour = verdict_colour(acc["verdict"])
    top = doc.y
    doc.page.rect(LEFT_MM, top, RIGHT_MM - LEFT_MM, 20.0, edge=colour, lw=1.6)
    doc.page.text(LEFT_MM + 4, top + 13.0, acc["verdict"], size=19, weight="bold",
                  color=colour)
    doc.page.text(LEFT_MM + 52, top + 6.0,
                  f"Cross-validated RMSE {L(acc['value_mm'])} mm (U = "
                  f"{L(cert['uncertainty']['cv_rmse']['expanded_mm'])} mm, k = 2), threshold "
                  f"{L(acc['threshold_mm'])} mm", size=8.6, weight="bold")
    doc.y = top + 8.0
    doc.paragraph(f"Rule: {acc['rule']}.", size=6.8, x_mm=LEFT_MM + 52,
                  width_mm=RIGHT_MM - LEFT_MM - 55)
    doc.y = top + 22.0
    doc.fields([(f"{r['id']}: {outcome_text(r)}", f"{r['rule']}. Outcome: {shown_detail(r)}"
                 + (f". To do: {advice(r)}" if r["held"] is not True else ""))
                for r in acc["rules"]], label_mm=34.0, size=7.4)
    doc.y += 1.0


def _uncertainty(doc: Document, cert: dict[str, Any]) -> None:
    doc.section("4  Measurement uncertainty of the stated figures", keep_mm=40)
    for key, title in (("cv_rmse", "cross-validated RMSE"),
                       ("validation", "validation: compensated distance error")):
        budget = cert["uncertainty"].get(key)
        if budget is None:
            continue
        rows = [[c["component"], c["source"], L(c["standard_uncertainty_mm"])
                 if c["standard_uncertainty_mm"] is not None else NOT_GIVEN]
                for c in budget["components"]]
        rows.append(["combined standard uncertainty u_c", "root sum of squares",
                     L(budget["combined_standard_mm"])])
        rows.append([f"expanded uncertainty U (k = {budget['coverage_factor']:g})", "k u_c",
                     L(budget["expanded_mm"])])
        doc.line(LEFT_MM, f"Budget of the {title}, mm", 8.0, weight="bold")
        doc.y += 0.5
        doc.table([Column("component", 50), Column("source", 106), Column("u, mm", 20, "right")],
                  rows, size=6.6, row_mm=3.6, bold_rows=(len(rows) - 1,))
        doc.paragraph(budget["note"][0].upper() + budget["note"][1:] + ".", size=7, color=GREY)
        doc.y += 1.0


def _method(doc: Document, cert: dict[str, Any]) -> None:
    method = cert["method"]
    s = method["settings"]
    doc.section("5  Method")
    cond = method["condition_number"]
    cond_text = format_figure(cond, "ratio")
    if cond is not None and cond > CONDITION_WARNING:
        cond_text += (f" (> {CONDITION_WARNING:.0f}: individual parameters are poorly "
                      "determined, see sigma)")
    doc.fields([
        ("Estimator", f"{method['estimator']}: {method['estimator_description']}"),
        ("Measurement model", f"{method['model']}: {method['model_description']}"),
        ("Cross-validation", method["cv_definition"]),
        ("Outliers", method["outlier_rule"] if s["exclude_outliers"]
         else "screening off: every pose used"),
        ("Parameter set", f"{len(method['identified'])} of {method['n_parameters']} identified "
                          + ("(MAP with the robot's tolerances as the prior; 'by the prior': "
                             "the poses say little, the value stays near nominal); "
                             if s.get("prior") == "tolerance" else
                             "(base set: QR with column pivoting of the column-scaled "
                             "Jacobian); ")
                          + f"{len(method['held_at_nominal'])} held at nominal (notes below)"),
        ("Condition number", cond_text),
        ("Solver", f"{method['status']}: {method['message']}"),
    ], size=7.8)


def _status(p: dict[str, Any], note: int) -> str:
    if not p["identified"]:
        return f"held at nominal [N{note}]"
    if p["plausible"] is False:
        return "identified, implausible !"
    by = {"data": "", "partly": ", partly by the data", "prior": ", by the prior"}.get(
        p.get("determined") or "data", "")
    if not p["significant"]:
        return f"identified{by}, not significant *"
    return f"identified{by}"


def _parameters(doc: Document, cert: dict[str, Any]) -> None:
    method, params = cert["method"], cert["results"]["parameters"]
    doc.section("6  Parameters: deviations from nominal", keep_mm=60)
    held = [p for p in params if not p["identified"]]
    rows, colours = [], {}
    for i, p in enumerate(params):
        note = held.index(p) + 1 if not p["identified"] else 0
        if note:
            colours[i] = GREY
        elif p["plausible"] is False:
            colours[i] = FAIL_COLOUR
        rows.append([p["name"], p["unit"], P(p["nominal"], p["unit"]),
                     P(p["deviation"], p["unit"]), P(p["sigma"], p["unit"]), _status(p, note)])
    doc.table(
        [Column("parameter", 24), Column("unit", 12, "center"), Column("nominal", 28, "right"),
         Column("deviation", 28, "right"), Column("sigma (k=1)", 28, "right"),
         Column("status", 54)],
        rows, size=7.3, row_mm=3.75, color_rows=colours,
    )
    notes = []
    if any(p["identified"] and not p["significant"] and p["plausible"] is not False
           for p in params):
        notes.append(f"* {method['significance_rule']}: the deviation cannot be told from "
                     "zero with these poses.")
    if any(p["plausible"] is False for p in params):
        notes.append(f"! {method['plausibility_rule']}: no robot arm is built that far from "
                     "its nominal geometry; the fit moved along a weakly determined direction.")
    notes.append("For anchor, hook and cable zero the 'nominal' column is the value fitted "
                 "before calibration (nominal kinematics) and the deviation is the change "
                 "from it.")
    notes += [f"[N{k}] {p['name']}: {p['reason']}" for k, p in enumerate(held, start=1)]
    for text in notes:
        doc.paragraph(text, size=6.9, color=GREY, after_mm=0.3)


def _plots(doc: Document, cert: dict[str, Any], joints_deg: np.ndarray) -> None:
    doc.new_page()
    doc.section("7  Plots")
    page, top = doc.page, doc.y
    width = RIGHT_MM - LEFT_MM - 14
    plots.residuals_per_pose(page.axes(LEFT_MM + 12, top + 4, width, 58), cert)
    plots.residual_histogram(page.axes(LEFT_MM + 12, top + 80, width, 46), cert)
    plots.joint_coverage(page.axes(LEFT_MM + 12, top + 148, width, 80), joints_deg,
                         cert["provenance"]["joint_coverage"])
    doc.new_page()


def _listing(doc: Document, title: str, lines: list[str]) -> None:
    doc.ensure(10)
    doc.line(LEFT_MM, title, 8.5, weight="bold")
    doc.y += 0.5
    if not lines:
        doc.paragraph("none", size=7.5)
        return
    for text in lines[:MAX_LISTED]:
        doc.paragraph(text, size=7.2, after_mm=0.2)
    if len(lines) > MAX_LISTED:
        doc.paragraph(f"... and {len(lines) - MAX_LISTED} more (all are in certificate.json)",
                      size=7.2, color=GREY)
    doc.y += 1.5


def _events(doc: Document, cert: dict[str, Any]) -> None:
    prov = cert["provenance"]
    doc.section("8  Outliers and skipped poses")
    _listing(doc, "Outliers (excluded from the fit, shown in the residual plots)", [
        f"session row {o['row']} (plan pose {o['plan_index']}): residual after "
        f"{L(o['residual_mm'])} mm" for o in prov["outliers"]])
    for title, lines in robustness.listings(cert):
        _listing(doc, title, lines)
    _listing(doc, "Skipped poses: given up, not in the data (from the session's event log)", [
        f"{e['time_utc']} {e['reason']}" for e in prov["skipped"]])
    if prov["skipped_then_collected"]:
        _listing(doc, "Skipped, then collected after a resume (in the data)", [
            f"{e['time_utc']} {e['reason']}" for e in prov["skipped_then_collected"]])
    _listing(doc, "Rejected attempts: failed their checks, then retaken or skipped", [
        f"{e['time_utc']} {e['reason']}" for e in prov["rejected_attempts"]])
    if prov["missing_plan_indices"]:
        _listing(doc, "Plan poses never stored",
                 [", ".join(str(i) for i in prov["missing_plan_indices"])])


def _coverage(doc: Document, cert: dict[str, Any]) -> None:
    doc.section("9  Joint-space coverage and validity envelope", keep_mm=32)
    j = lambda v: format_figure(v, "joint_deg")  # noqa: E731
    doc.table(
        [Column("joint", 20), Column("min, deg", 30, "right"), Column("max, deg", 30, "right"),
         Column("limit min, deg", 32, "right"), Column("limit max, deg", 32, "right"),
         Column("of range, %", 30, "right")],
        [[c["joint"], j(c["min_deg"]), j(c["max_deg"]), j(c["limit_min_deg"]),
          j(c["limit_max_deg"]), format_figure(c["coverage_percent"], "percent")]
         for c in cert["provenance"]["joint_coverage"]],
        size=7.5, row_mm=4.2,
    )
    doc.y += 1.0
    doc.paragraph(f"Validity envelope: the calibration is {cert['envelope']['text']}. "
                  "Outside it, nothing bounds its error.", size=7.5)
    doc.ensure(52)
    plots.envelope(doc.page.axes(LEFT_MM + 10, doc.y + 6, RIGHT_MM - LEFT_MM - 14, 38), cert)
    doc.y += 52


def _remarks(doc: Document, cert: dict[str, Any]) -> None:
    prov, method, params = cert["provenance"], cert["method"], cert["results"]["parameters"]
    doc.section("10  Remarks")
    remarks = [
        "The identified parameters are valid for the robot as measured, with the cable anchor "
        "and hook as installed, and inside the joint ranges of section 9.",
        f"Uncertainties (sigma) are standard uncertainties (k = 1) from the fit's covariance; "
        f"{method['significance_rule']}.",
    ]
    cond = method["condition_number"]
    if cond is not None and cond > CONDITION_WARNING:
        remarks.append(
            f"The condition number {format_figure(cond, 'ratio')} exceeds "
            f"{CONDITION_WARNING:.0f}: some parameter combinations are weakly determined by "
            "these poses; the cable-length figures are reliable, individual parameters less so.")
    implausible = [p["name"] for p in params if p["plausible"] is False]
    if implausible:
        remarks.append(
            f"{len(implausible)} identified deviation(s) are implausible "
            f"({method['plausibility_rule']}): {', '.join(implausible)}. The verdict fails on "
            "them: these parameters must not be read as physical link errors, and the "
            "calibration must not be applied outside the poses it was fitted to. A prior "
            "(identify with the tolerance prior) or poses spread over more of each joint's "
            "range (section 9) would determine them.")
    if not prov["session_complete"]:
        remarks.append("The session was not closed complete: the certificate covers the poses "
                       "stored at the time of issue only.")
    remarks.append("Software: " + ", ".join(f"{k} {v}" for k, v in cert["software"].items()))
    for text in remarks:
        doc.paragraph("- " + text, size=7.5)


def _signatures(doc: Document, cert: dict[str, Any]) -> None:
    doc.section("11  Signatures", keep_mm=36)
    roles = [("Calibrated by", cert["identity"]["operator"]), ("Checked by", ""),
             ("Approved by (head of laboratory)", "")]
    width = (RIGHT_MM - LEFT_MM) / 3
    top = doc.y + 4.0
    for k, (role, name) in enumerate(roles):
        x = LEFT_MM + k * width
        doc.page.text(x, top, role, size=8, weight="bold")
        for j, label in enumerate(("Name", "Date", "Signature")):
            y = top + 10 + j * 10
            doc.page.hline(y, x + 16, x + width - 6, lw=0.5)
            doc.page.text(x, y, label, size=7, color=GREY)
            if label == "Name" and name:
                doc.page.text(x + 17, y - 1.2, wrap(name, width - 24, 7.0)[0], size=7.0)
    doc.y = top + 32


def _annex(doc: Document, cert: dict[str, Any]) -> None:
    res = cert["results"]["residuals_mm"]
    n = len(res["before"])
    per_page = ANNEX_ROWS_PER_COLUMN * ANNEX_COLUMNS
    cols = [Column("row", 10, "right"), Column("before", 15, "right"),
            Column("after", 15, "right"), Column("cv", 15, "right")]
    gap = (RIGHT_MM - LEFT_MM - ANNEX_COLUMNS * 55) / (ANNEX_COLUMNS - 1)
    for first in range(0, n, per_page):
        doc.new_page()
        doc.section("Annex A  Residual of every pose, mm" + (" (continued)" if first else ""))
        doc.paragraph("Residual = predicted - measured cable length, by session row; cv = "
                      "cross-validated (blank for outliers, which are not in the fit).",
                      size=7, color=GREY)
        top = doc.y
        for c in range(ANNEX_COLUMNS):
            start = first + c * ANNEX_ROWS_PER_COLUMN
            rows = [[str(i), L(res["before"][i]), L(res["after"][i]),
                     "" if res["cv"][i] is None else L(res["cv"][i])]
                    for i in range(start, min(n, start + ANNEX_ROWS_PER_COLUMN))]
            if rows:
                doc.y = top
                doc.table(cols, rows, size=6.5, row_mm=3.45, x_mm=LEFT_MM + c * (55 + gap),
                          new_pages=False)


def render_pdf(
    cert: dict[str, Any], joints_deg: np.ndarray, path: str | Path, issued: dt.datetime
) -> int:
    """Write the certificate PDF to `path` (A4, see the module docstring); return pages."""
    metadata = {
        "Title": f"Calibration certificate {cert['certificate_id']}",
        "Author": f"station {cert['station_version']}",
        "Subject": f"{cert['identity']['robot']['model']} kinematic calibration",
        "Keywords": f"session-sha256 {cert['provenance']['session_sha256']}",
        "CreationDate": issued,
        "ModDate": issued,
    }
    # The PDF's standard fonts (Helvetica, Courier): nothing to embed or subset, text
    # laid out from their AFM metrics, a third of the time of embedding DejaVu Sans;
    # the certificate's text is ASCII, and stays selectable and extractable.
    style = {"pdf.use14corefonts": True, "font.family": "sans-serif",
             "font.sans-serif": ["Helvetica"], "font.monospace": ["Courier"],
             "axes.unicode_minus": False,
             # titles at the top of their axes (nothing is drawn above a plot): matplotlib
             # then skips measuring every tick label to place them
             "axes.titley": 1.0}
    # their regular weight is "Medium" in the AFM files: matplotlib says so for every text
    font_log = logging.getLogger("matplotlib.font_manager")
    level = font_log.level
    font_log.setLevel(logging.ERROR)
    try:
        return _render(cert, joints_deg, path, metadata, style)
    finally:
        font_log.setLevel(level)


def _validation(doc: Document, cert: dict[str, Any]) -> None:
    """The validation section (station.certificate.validation), when attached: the
    before/after table, the per-pose plot, the session's hash."""
    section = cert.get("validation")
    if not section or "errors_mm" not in section:
        return
    doc.section("Validation on fresh poses (compensated targets)", keep_mm=100)
    doc.paragraph(
        f"{section['n_poses']} fresh poses inside the calibration's envelope, measured with "
        "the compensated joints and again with the uncompensated ones (station validate). "
        "Error: measured minus expected cable length at the intended point, mm; "
        "repeatability: 3 poses visited 5 times, mean + 3 s of the deviations (ISO 9283 RP "
        "along the cable).", size=7.2)

    def cell(value: Any) -> str:
        return "n/a" if value is None else L(value)

    rows = [[which, cell(f["rmse_mm"]), cell(f["mean_abs_mm"]), cell(f["max_mm"]),
             cell(f["repeatability_mm"]), str(f["n_measured"])]
            for which, f in (("uncompensated", section["uncompensated"]),
                             ("compensated", section["compensated"]))]
    doc.table([Column("targets", 40), Column("RMSE", 24, "right"),
               Column("mean |e|", 24, "right"), Column("max |e|", 24, "right"),
               Column("repeatability", 28, "right"), Column("poses", 16, "right")],
              rows, size=7.2, row_mm=3.8)
    doc.paragraph(f"Validation session {section['session_file']}, SHA-256 "
                  f"{section['session_sha256']}; calibration applied: "
                  f"{section['calibration_digest']}", size=6.6)
    doc.ensure(62)
    page, top = doc.page, doc.y
    plots.errors_per_pose(page.axes(LEFT_MM + 12, top + 2, RIGHT_MM - LEFT_MM - 14, 50),
                          section)
    doc.y = top + 62


def _render(cert: dict[str, Any], joints_deg: np.ndarray, path: str | Path,
            metadata: dict[str, Any], style: dict[str, Any]) -> int:
    with matplotlib.rc_context(style):
        doc = Document()
        _title_block(doc, cert)
        _verdict(doc, cert)
        _identity(doc, cert)
        _measurement(doc, cert)
        _results(doc, cert)
        _uncertainty(doc, cert)
        _validation(doc, cert)  # station validate's section, when attached
        doc.new_page()
        _method(doc, cert)
        _parameters(doc, cert)
        _plots(doc, cert, joints_deg)
        _events(doc, cert)
        _coverage(doc, cert)
        _remarks(doc, cert)
        _signatures(doc, cert)
        _annex(doc, cert)
        pages = [p for p in doc.pages if p.has_content]
        with PdfPages(path, metadata=metadata) as pdf:
            for number, page in enumerate(pages, start=1):
                _frame(page, cert, number, len(pages))
                pdf.savefig(page.fig)
    return len(pages)
