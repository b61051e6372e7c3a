"""Identification: choose the method and the model, run the identify step
(`station.run.identify.identify_session`, the same as `station identify`) in a worker,
see the figures before and after, the cross-validation, a residual plot per pose and the
parameter table with sigma and identifiability; then the job's next steps (validate,
certify, compensate: their keys in the footer, their state in the steps line).

The calibration JSON is written next to the session (`<session>.calibration.json`), as
`station identify --out` writes it. The fit tells its stages as they start (the fit, the
outlier screening, each cross-validation fold), so the bar shows how far it is. A
validation or check session is not identified: it measured a calibration, it does not
make one.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical, VerticalScroll
from textual.widgets import (
    DataTable,
    Footer,
    Header,
    Label,
    ProgressBar,
    Select,
    Static,
    TabbedContent,
    TabPane,
)

from station import run as steps
from station import session
from station.errors import StationError
from station.identify import DEFAULT_METHOD, METHODS
from station.model.calibration_report import FindingKind
from station.model.held import Held, HoldCause
from station.model.measurement import DEFAULT_MODEL, MODELS
from station.model.report import robustness_summary
from station.tui.screens.step_screen import STEP_BINDINGS, StepScreen
from station.tui.sessions import beside_session
from station.tui.widgets.notice_line import NoticeLine
from station.tui.widgets.residual_bars import ResidualBars, nice_scale


def calibration_path(session_path: Path) -> Path:
    return session_path.with_name(session_path.stem + ".calibration.json")


def metric_rows(cal: Any) -> list[tuple[str, str, str, str]]:
    rows = []
    for key, label in (("before", "before (nominal)"), ("after", "after (in-sample)"),
                       ("cv", "cross-validated")):
        m = cal.metrics.get(key)
        if m is None:
            rows.append((label, "-", "-", "-"))
        else:
            rows.append((label, f"{m['rmse_mm']:.4f}", f"{m['mean_abs_mm']:.4f}",
                         f"{m['max_mm']:.4f}"))
    return rows


STATUS_WIDTH = 22  # the status column fits an 80-column terminal


def short_reason(held: Held | None) -> str:
    """Why a parameter stayed at nominal, short enough for the table's last column (the
    whole reason is shown under the table for the highlighted row)."""
    if held is None:
        text = "held at nominal"
    elif held.cause is HoldCause.COMBINATION and held.partners:
        more = len(held.partners) - 1
        text = "held ≈ " + held.partners[0] + (f" +{more}" if more else "")
    elif held.cause is HoldCause.NO_EFFECT:
        text = "held, no effect"
    elif held.cause is HoldCause.CONVENTION:
        text = "held by convention"
    else:
        text = f"held: {held.reason}" if held.reason else "held at nominal"
    return text if len(text) <= STATUS_WIDTH else text[: STATUS_WIDTH - 1] + "…"


def parameter_rows(cal: Any) -> list[tuple[str, ...]]:
    """name, nominal, deviation, sigma, unit, identified-or-reason (display units)."""
    rows = []
    for k, p in enumerate(cal.to_json()["parameters"]):
        sigma = "-" if p["sigma"] is None else f"{p['sigma']:.4g}"
        status = "identified" if p["identified"] else short_reason(cal.held.get(k))
        rows.append((p["name"], f"{p['nominal']:.4f}", f"{p['deviation']:+.5f}", sigma, p["unit"],
                     status))
    return rows


def _poses_text(rows: list[int], most: int = 12) -> str:
    """1-based pose numbers, the first `most` of them."""
    shown = ", ".join(str(i + 1) for i in rows[:most])
    return shown + (f" and {len(rows) - most} more" if len(rows) > most else "")


def robustness_lines(cal: Any) -> list[str]:
    """The summary's lines on the robust fit (markup): the outlier poses and their share,
    the blocks of consecutive outliers, the cable-zero drift found from the reference
    visits, and the fit's other warnings. Pose numbers are 1-based (CAL.json: 0-based)."""
    summary = robustness_summary(cal)
    flagged = summary.flagged
    lines = []
    if flagged:
        lines.append(f"[yellow]{len(flagged)} outlier pose(s)[/yellow] ({summary.share:.1%}), "
                     f"{summary.treatment}: "
                     f"poses {_poses_text(flagged)}")
    else:
        lines.append("no outlier poses" + (f" ({summary.loss} loss)" if summary.loss else ""))
    if summary.blocks:
        spans = ", ".join(f"{a + 1}-{b + 1}" for a, b in summary.blocks)
        lines.append(f"[yellow]{len(summary.blocks)} block(s) of consecutive outliers[/yellow]: "
                     f"poses {spans} (the set-up probably changed there)")
    drift = summary.drift
    if drift:
        colour = "yellow" if drift.get("status") == "found" else "dim"
        lines.append(f"[{colour}]drift:[/{colour}] {escape(str(drift.get('message', '')))}")
    said = (FindingKind.OUTLIER_BLOCKS, FindingKind.OUTLIERS_KEPT)  # the lines above say them
    for warning in summary.warnings:
        if warning.kind not in said:
            lines.append(f"[yellow]warning:[/yellow] {escape(warning.text)}")
    return lines


class IdentifyScreen(StepScreen):
    """See the module docstring."""

    TITLE = "Identification"
    STEP = "identify"
    BINDINGS = [
        Binding("r", "run", "Run"),
        *STEP_BINDINGS,
        # the tabs' titles show their keys: the footer keeps its room for the steps
        Binding("1", "tab('figures')", "Figures", show=False),
        Binding("2", "tab('residuals')", "Residuals", show=False),
        Binding("3", "tab('parameters')", "Params", show=False),
        # on the parameter table only (check_action): it has the focus there, so Up/Down
        # move its cursor and PgDn/PgUp page it
        Binding("pagedown", "page(1)", "Rows", key_display="↓/PgDn", priority=True),
        Binding("pagedown", "more(1)", "More", key_display="PgDn", priority=True),
        Binding("pageup", "page(-1)", "Page up", show=False, priority=True),
        Binding("pageup", "more(-1)", "Back up", show=False, priority=True),
        Binding("escape", "back", "Back"),
    ]

    def __init__(self, *, session_path: Path | None = None, autorun: bool = False) -> None:
        super().__init__()
        self.session_path = session_path
        self.autorun = autorun
        self.running = False
        self.started = 0.0
        self.has_cartesian = True
        self.n_poses = 0
        self.geometry: Any = None  # station.run.geometry.IdentificationGeometry of the last run
        self.refused = ""  # why this session is not identified ("" when it can be)

    def compose(self) -> ComposeResult:
        yield Header(icon="")
        yield self.steps_line()
        with Vertical(id="identify-body"):
            yield Static("", id="id-session")
            with Horizontal(id="id-options"):
                yield Label("Method ", classes="inline-label")
                yield Select([(m, m) for m in METHODS], value=DEFAULT_METHOD, allow_blank=False,
                             compact=True, id="method")
                yield Label("  Model ", classes="inline-label")
                yield Select([(m, m) for m in MODELS], value=DEFAULT_MODEL, allow_blank=False,
                             compact=True, id="model")
                yield Label("  Enter opens, Tab moves", classes="inline-label")
            yield ProgressBar(total=1.0, show_eta=False, id="id-bar")
            yield Static("", id="id-status")
            with TabbedContent(initial="figures", id="id-tabs"):
                with TabPane("1 Figures", id="figures"), VerticalScroll(id="figures-body"):
                    yield DataTable(id="metrics", cursor_type="none", zebra_stripes=True)
                    yield Static("", id="id-summary")
                with TabPane("2 Residuals", id="residuals"):
                    yield ResidualBars("before (nominal)", id="res-before", bar_style="#d9822b")
                    yield ResidualBars("after", id="res-after", bar_style="#4f8fdc")
                with TabPane("3 Parameters", id="parameters"):
                    yield DataTable(id="params", zebra_stripes=True, cursor_type="row")
                    yield Static("", id="param-reason")
        yield NoticeLine(id="notice")
        yield Footer()

    def on_mount(self) -> None:
        state = self.app.state
        if self.session_path is None:
            self.session_path = state.session_path
        metrics = self.query_one("#metrics", DataTable)
        metrics.add_columns("residual, mm", "RMSE", "mean |e|", "max")
        params = self.query_one("#params", DataTable)
        params.add_columns("parameter", "nominal", "deviation", "sigma", "unit", "status")
        self.query_one("#id-bar", ProgressBar).display = False
        self.query_one("#id-session", Static).update(
            f"Session [b]{escape(self.session_path.name)}[/b]")
        self.set_status("press r to identify the parameters from this session")
        if state.calibration is not None and state.session_path == self.session_path:
            self.show(state.calibration)
            name = beside_session(state.calibration_path, self.session_path)
            self.set_status(f"the calibration in {escape(name)}; r runs it again")
        self.load_session_info()

    @work(thread=True, exclusive=True, group="identify-info", exit_on_error=False)
    def load_session_info(self) -> None:
        try:
            s = session.read_session(self.session_path)
            data = s.pose_data()
        except StationError as exc:
            self.app.call_from_thread(self.notify, str(exc), severity="error", timeout=10)
            return
        purpose = str((s.config or {}).get("purpose") or "calibration")
        self.app.call_from_thread(self._session_info, s.n_poses, s.plan_joints_deg.shape[0],
                                  s.complete, data.cartesian_mm is not None, purpose)

    def _session_info(self, n: int, n_plan: int, complete: bool, has_cartesian: bool,
                      purpose: str = "calibration") -> None:
        self.n_poses = n
        self.has_cartesian = has_cartesian
        if not has_cartesian:
            self.query_one("#model", Select).value = "joints"
        state = "complete" if complete else "incomplete"
        self.query_one("#id-session", Static).update(
            f"Session [b]{escape(self.session_path.name)}[/b]: {n} of {n_plan} poses, {state}"
            + ("" if has_cartesian else "; no controller positions (joints model only)"))
        if purpose != "calibration":
            self.refused = (f"this is a {purpose} session: it measured a calibration, it is "
                            "not identified (pick a calibration session: Setup, F3)")
            self.set_status(f"[yellow]{escape(self.refused)}[/yellow]")
            return
        if self.autorun:
            self.autorun = False
            self.action_run()

    def set_status(self, text: str) -> None:
        self.query_one("#id-status", Static).update(text)

    # -- running -----------------------------------------------------------------------------
    def action_run(self) -> None:
        if self.running:
            return
        if self.refused:
            self.notify(self.refused, severity="warning")
            return
        request = self.request()
        method, model = request.method, request.model
        if model == "cartesian" and not self.has_cartesian:
            self.notify("this session has no controller positions: use the joints model",
                        severity="error")
            return
        self.running = True
        self.started = time.monotonic()
        bar = self.query_one("#id-bar", ProgressBar)
        bar.update(total=1.0, progress=0.0)
        bar.display = True
        self.set_status(f"identifying with {method}, model {model} (fit, then 10-fold "
                        "cross-validation) ...")
        self.identify(request)

    def request(self) -> Any:
        """The `station.run.identify.IdentifyRequest` of the selectors: the method and the
        model chosen, everything else as `station identify` defaults it (10 folds, seed 0,
        the tolerance prior, the robust fit, the session's robot, hook and sigmas)."""
        return steps.IdentifyRequest(method=str(self.query_one("#method", Select).value),
                               model=str(self.query_one("#model", Select).value))

    def _progress(self, text: str, fraction: float) -> None:
        self.query_one("#id-bar", ProgressBar).update(progress=fraction)
        self.set_status(f"identifying: {escape(text)} ...")

    @work(thread=True, exclusive=True, group="identify", exit_on_error=False)
    def identify(self, request: Any) -> None:
        app = self.app
        out = calibration_path(self.session_path)
        try:  # with the geometry the session's cell records (station.run.geometry)
            identified = steps.identify_session(
                self.session_path, request, out=out,
                progress=lambda text, fraction: app.call_from_thread(self._progress, text,
                                                                     fraction))
        except (StationError, Exception) as exc:
            app.call_from_thread(self._failed, str(exc))
            return
        self.geometry = identified.geometry
        app.call_from_thread(self._done, identified, out)

    def _failed(self, message: str) -> None:
        self.running = False
        self.query_one("#id-bar", ProgressBar).display = False
        self.set_status(f"[red]identification failed[/red]: {escape(message)}")
        self.notify(f"identification failed: {message}", severity="error", timeout=10)

    def _done(self, identified: Any, out: Path) -> None:
        self.running = False
        self.app.state.new_calibration(identified.calibration, out, identified.settings)
        self.query_one("#id-bar", ProgressBar).display = False
        elapsed = time.monotonic() - self.started
        self.show(identified.calibration)
        took = "" if self.app.state.options.frozen_clock else f" in {elapsed:.1f} s"
        self.set_status(f"done{took}; wrote {escape(beside_session(out, self.session_path))}")
        self.query_one("#figures-body", VerticalScroll).scroll_home(animate=False)
        self.notify(out.name, title="Calibration written", timeout=4)
        self.refresh_steps()


    # -- showing -----------------------------------------------------------------------------
    def show(self, cal: Any) -> None:
        metrics = self.query_one("#metrics", DataTable)
        metrics.clear()
        for row in metric_rows(cal):
            metrics.add_row(*row)
        n_id = int(np.sum(cal.identified))
        lines = [
            f"method [b]{cal.method}[/b], model [b]{cal.model}[/b], {cal.n_poses} poses; "
            f"identified {n_id} of {cal.identified.size} parameters",
            *([f"geometry: {escape(self.geometry.describe())}"] if self.geometry else []),
            f"condition number {cal.condition_number:.3g}"
            + ("  [yellow](high: trust the calibration inside the measured workspace "
               "only)[/yellow]" if cal.condition_number > 1e3 else ""),
        ]
        lines += robustness_lines(cal)
        cv = cal.metrics.get("cv")
        if cv is not None:
            lines.append(f"cross-validated RMSE {cv['rmse_mm']:.4f} mm: each pose predicted by "
                         "a fit that did not see it")
        self.query_one("#id-summary", Static).update("\n".join(lines))
        before = np.asarray(cal.residuals_before_mm, float)
        after = np.asarray(cal.residuals_after_mm, float)
        finite = np.abs(before[np.isfinite(before)])
        scale = nice_scale(float(finite.max()) if finite.size else 0.0)
        self.query_one("#res-before", ResidualBars).set_data(before, scale)
        m = cal.metrics
        self.query_one("#res-before", ResidualBars).label = \
            f"before (nominal), RMSE {m['before']['rmse_mm']:.4f} mm"
        bars = self.query_one("#res-after", ResidualBars)
        finite = np.abs(after[np.isfinite(after)])
        after_scale = nice_scale(float(finite.max()) if finite.size else 0.0)
        bars.label = (f"after, RMSE {m['after']['rmse_mm']:.4f} mm"
                      + ("" if after_scale == scale else f" (scale x{scale / after_scale:.0f})"))
        bars.set_data(after, after_scale)
        params = self.query_one("#params", DataTable)
        params.clear()
        for row in parameter_rows(cal):
            params.add_row(*row)

    # -- keys --------------------------------------------------------------------------------
    def action_tab(self, tab: str) -> None:
        self.query_one(TabbedContent).active = tab
        if tab == "parameters":  # the table takes Up/Down/PgDn, not the Method selector
            self.query_one("#params", DataTable).focus()
        self.refresh_bindings()

    def on_tabbed_content_tab_activated(self, event: TabbedContent.TabActivated) -> None:
        if event.pane.id == "parameters":
            self.query_one("#params", DataTable).focus()
        self.refresh_bindings()

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        tabs = self.query(TabbedContent)
        if not tabs:  # the footer asks while the screen is still being composed
            return True
        active = tabs.first().active
        if action == "page":
            return active == "parameters"
        if action == "more":  # the figures' summary scrolls when it is longer than the room
            return active == "figures"
        return super().check_action(action, parameters)

    def action_step(self, name: str) -> None:
        if self.running:
            self.notify("the identification is running: wait for it to finish",
                        severity="warning")
            return
        super().action_step(name)

    def action_more(self, pages: int) -> None:
        body = self.query_one("#figures-body", VerticalScroll)
        if pages > 0:
            body.scroll_page_down(animate=False)
        else:
            body.scroll_page_up(animate=False)

    def action_page(self, pages: int) -> None:
        table = self.query_one("#params", DataTable)
        table.focus()
        if pages > 0:
            table.action_page_down()
        else:
            table.action_page_up()

    def on_data_table_row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if event.data_table.id != "params" or self.app.state.calibration is None:
            return
        cal = self.app.state.calibration
        k = event.cursor_row
        names = cal.names
        if not 0 <= k < len(names):
            return
        held = cal.held.get(k) if not cal.identified[k] else None
        reason = "" if held is None else held.reason
        text = f"[b]{escape(names[k])}[/b]: " + (escape(reason) if reason else
                                                 "identified from the data")
        self.query_one("#param-reason", Static).update(text)

    def action_back(self) -> None:
        self.app.pop_screen()

