"""History and checks: the robot's calibrations and drift checks, the current one, the
drift trend; rollback and a drift check.

For the robot in the cell (its [identity] serial), the registry's certificates and checks
newest first (`station.run.history.robot_history`, the registry's own `current` mark),
the trend of the current calibration's checks as a small plot scaled to its recalibrate
threshold, and what each highlighted entry is. `m` makes the highlighted certificate the
current calibration, after a yes (`station history --make-current`). `d` runs a drift
check on the connected devices (`station.run.check.run_check`, as `station check`): the
current calibration's reference poses measured and compared, the verdict ok / watch /
recalibrate shown with its figures and recorded in the history. `x` stops a check.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

from rich.console import Group
from rich.markup import escape
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, ProgressBar, Static

from station import run as steps
from station.collect.events import Progress
from station.errors import StationError
from station.tui.screens.confirm import ConfirmScreen
from station.tui.sessions import shown_path, slug
from station.tui.widgets.hanging import hanging
from station.tui.widgets.next_step import NextStep
from station.tui.widgets.notice_line import NoticeLine
from station.tui.widgets.trend import COLOURS, trend_bars

VERDICT_ADVICE = {
    "ok": "the robot measures as it did when calibrated",
    "watch": "the error has grown: check again soon, and after any crash or service",
    "recalibrate": "the calibration no longer holds: collect a new session (Setup, F5), "
                   "identify and certify it",
}


def figure(value: Any) -> str:
    return "-" if value is None else f"{value:.4f}"


def entry_row(entry: dict[str, Any], current_id: int | None) -> tuple[str, ...]:
    """One table row (it fits 80 columns): current mark, id, when (to the minute), the
    certificate id or "drift check", verdict, RMSE."""
    what = entry["certificate_id"] or "drift check"
    when = str(entry["recorded_utc"]).replace("T", " ")[:16]
    return ("●" if entry["id"] == current_id else "", str(entry["id"]), when, what,
            entry["verdict"], figure(entry["rmse_mm"]))


def check_lines(doc: dict[str, Any]) -> list[str]:
    """A drift check's result (CHECK.json's content) as markup lines."""
    t = doc["thresholds_mm"]
    verdict = doc["verdict"]
    colour = COLOURS.get(verdict, "")
    return [
        f"[b]Drift check[/b]  [b][{colour}]{verdict.upper()}[/{colour}][/b]: "
        f"{escape(VERDICT_ADVICE.get(verdict, ''))}",
        f"  {doc['n_poses']} of {doc['n_planned']} reference poses, RMS length error "
        f"{doc['rmse_mm']:.4f} mm, max {doc['max_mm']:.4f} mm (watch above "
        f"{t['watch']:.4f} mm, recalibrate above {t['recalibrate']:.4f} mm)",
        f"  calibration {doc['calibration_digest'][:12]}; {escape(Path(doc['session_path']).name)}"
        f", entry {doc.get('registry_entry', '-')} of the history",
    ]


class HistoryScreen(Screen):
    """See the module docstring."""

    TITLE = "History"
    AUTO_FOCUS = "#hist-table"
    BINDINGS = [
        Binding("m", "make_current", "Make current"),
        Binding("d", "check", "Drift check"),
        Binding("x", "stop", "Stop"),
        Binding("r", "reload", "Reload"),
        Binding("escape", "back", "Back"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.history: Any = None  # station.run.history.RobotHistory
        self.checking = False
        self.run_: Any = None  # the check's CollectionRun while it runs
        self.result: dict[str, Any] | None = None

    def compose(self) -> ComposeResult:
        yield Header(icon="")
        with Vertical(id="history-body"):
            yield Static("", id="hist-what")
            yield DataTable(id="hist-table", cursor_type="row", zebra_stripes=True)
            yield Static("", id="hist-entry")
            yield Static("", id="hist-trend")
            yield ProgressBar(total=1, show_eta=False, id="hist-bar")
            yield Static("", id="hist-check")
        yield NextStep(id="next-step")
        yield NoticeLine(id="notice")
        yield Footer()

    def on_mount(self) -> None:
        table = self.query_one("#hist-table", DataTable)
        table.add_columns("", "id", "recorded (UTC)", "certificate", "verdict", "rmse mm")
        self.query_one("#hist-bar", ProgressBar).display = False
        self.sub_title = f"robot {self.serial or '(no serial)'}"
        self.next_step("reading the history ...")
        self.load()

    @property
    def serial(self) -> str:
        return self.app.state.config.identity.robot_serial

    def next_step(self, text: str) -> None:
        self.query_one(NextStep).text = text

    # -- reading -----------------------------------------------------------------------------
    @work(thread=True, exclusive=True, group="history", exit_on_error=False)
    def load(self) -> None:
        try:
            history = steps.robot_history(self.app.state.config)
        except (StationError, Exception) as exc:
            self.app.call_from_thread(self.notify, f"history: {exc}", severity="error",
                                      timeout=10)
            return
        self.app.call_from_thread(self.show, history)

    def show(self, history: Any) -> None:
        self.history = history
        table = self.query_one("#hist-table", DataTable)
        table.clear()
        current = history.current
        for entry in history.entries:
            table.add_row(*entry_row(entry, None if current is None else current["id"]),
                          key=str(entry["id"]))
        where = shown_path(history.registry_shown)
        self.query_one("#hist-what", Static).update(
            f"Robot [b]{escape(history.robot_serial or '(no serial)')}[/b]: "
            f"{len(history.entries)} {'entry' if len(history.entries) == 1 else 'entries'} in "
            f"{escape(where)}, newest first; ● = its "
            "current calibration"
            + ("" if current is None else f" ({escape(str(current['certificate_id']))})"))
        self.show_trend()
        if not history.entries:
            self.next_step("no certificate of this robot yet: write one (Identification, c)")
        elif self.result is None:
            self.next_step("d checks the current calibration for drift (the robot moves to "
                           "its reference poses); m makes the highlighted certificate current")
        self.refresh_bindings()

    def show_trend(self) -> None:
        history = self.history
        current = history.current if history is not None else None
        widget = self.query_one("#hist-trend", Static)
        if current is None:
            widget.update("")
            return
        checks = [e for e in history.checks()
                  if e["calibration_digest"] == current["calibration_digest"]
                  and e["rmse_mm"] is not None]
        if not checks:
            widget.update("Drift trend: no check of the current calibration yet (d runs one)")
            return
        limits = checks[-1]["detail"].get("thresholds_mm") or {}
        recalibrate = float(limits.get("recalibrate") or checks[-1]["threshold_mm"] or 0.0)
        bars = trend_bars([e["rmse_mm"] for e in checks], [e["verdict"] for e in checks],
                          recalibrate)
        widget.update(f"Drift trend of the current calibration ({len(checks)} checks, oldest "
                      f"first): {bars}  last {checks[-1]['rmse_mm']:.4f} mm, recalibrate "
                      f"above {recalibrate:.4f} mm")

    @on(DataTable.RowHighlighted, "#hist-table")
    def highlighted(self, event: DataTable.RowHighlighted) -> None:
        entry = self.highlighted_entry()
        if entry is None:
            return
        d = entry.get("detail") or {}
        if entry["kind"] == "certificate":
            text = (f"entry {entry['id']}: {entry['method']}/{entry['model']}, "
                    f"{d.get('n_poses', '-')} poses measured "
                    f"{escape(str(entry['measured_utc']))}, max {figure(entry['max_mm'])} mm"
                    + ("; the current calibration" if self.is_current(entry) else
                       "; m makes it current"))
        else:
            text = (f"entry {entry['id']}: drift check of calibration "
                    f"{entry['calibration_digest'][:12]}, {d.get('n_poses', '-')} poses, max "
                    f"{figure(entry['max_mm'])} mm: {entry['verdict']}")
        self.query_one("#hist-entry", Static).update(text)

    def is_current(self, entry: dict[str, Any]) -> bool:
        current = self.history.current if self.history is not None else None
        return current is not None and current["id"] == entry["id"]

    def highlighted_entry(self) -> dict[str, Any] | None:
        if self.history is None or not self.history.entries:
            return None
        row = self.query_one("#hist-table", DataTable).cursor_row
        entries = self.history.entries
        return entries[row] if 0 <= row < len(entries) else None

    def action_reload(self) -> None:
        self.load()

    # -- rollback ----------------------------------------------------------------------------
    def action_make_current(self) -> None:
        entry = self.highlighted_entry()
        if entry is None or self.checking:
            return
        if entry["kind"] != "certificate":
            self.notify("a drift check is not a calibration: highlight a certificate",
                        severity="warning")
            return
        if self.is_current(entry):
            self.notify("this is already the current calibration", timeout=4)
            return

        def answered(yes: bool | None) -> None:
            if yes:
                self.make_current(int(entry["id"]))

        self.app.push_screen(ConfirmScreen(
            f"Make certificate {entry['certificate_id']} current?",
            f"Entry {entry['id']}, recorded {entry['recorded_utc']}, verdict "
            f"{entry['verdict']}: drift checks and `station check` then use this calibration "
            f"of robot {entry['robot_serial'] or '(no serial)'}."), answered)

    @work(thread=True, exclusive=True, group="history", exit_on_error=False)
    def make_current(self, entry_id: int) -> None:
        app = self.app
        try:
            entry = steps.make_current(app.state.config, entry_id)
            history = steps.robot_history(app.state.config)
        except (StationError, Exception) as exc:
            app.call_from_thread(self.notify, f"not changed: {exc}", severity="error",
                                 timeout=10)
            return
        app.call_from_thread(self.notify, f"{entry['certificate_id']} is the current "
                                          "calibration", title="History", timeout=5)
        app.call_from_thread(self.show, history)

    # -- the drift check ---------------------------------------------------------------------
    def action_check(self) -> None:
        if self.checking:
            return
        app = self.app
        if self.history is None or self.history.current is None:
            self.notify("the robot has no calibration in the history to check: certify one",
                        severity="warning")
            return
        if not app.robot_ready:
            self.notify("the drift check moves the robot: connect the devices on Setup (F2) "
                        "with RAPID running", severity="error", timeout=8)
            return
        self.checking = True
        self.result = None
        self.query_one("#hist-check", Static).update("")
        bar = self.query_one("#hist-bar", ProgressBar)
        bar.update(total=app.state.config.check.n_poses, progress=0)
        bar.display = True
        self.next_step("the robot moves to the reference poses: keep clear of the cell (x "
                       "stops)")
        self.refresh_bindings()
        self.check()

    def check_paths(self) -> Path:
        o = self.app.state.options
        stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
        return o.sessions_dir / "checks" / f"{stamp}_{slug(self.serial or 'robot')}.check.json"

    @work(thread=True, exclusive=True, group="check", exit_on_error=False)
    def check(self) -> None:
        app, state = self.app, self.app.state
        config = state.config
        out = self.check_paths()
        request = steps.CheckRequest(cell=config, sim=app.sim_request(),
                                     n_poses=config.check.n_poses, operator=state.operator,
                                     given=steps.OpenCell(app.bench.devices, state.cell))

        def progress(event: Any) -> None:
            if isinstance(event.payload, Progress):
                app.call_from_thread(self._pose_done, event.payload.done, event.payload.total)

        try:
            out.parent.mkdir(parents=True, exist_ok=True)
            doc = steps.run_check(request, out, report=lambda text: None, subscribers=[progress],
                            on_run=lambda run: setattr(self, "run_", run))
        except (StationError, Exception) as exc:
            app.call_from_thread(self._check_failed, str(exc))
            return
        finally:
            self.run_ = None
        app.call_from_thread(self._checked, doc)

    def _pose_done(self, done: int, total: int) -> None:
        self.query_one("#hist-bar", ProgressBar).update(total=total, progress=done)
        self.query_one("#hist-check", Static).update(f"drift check: pose {done} of {total}")

    def _check_failed(self, message: str) -> None:
        self.checking = False
        self.query_one("#hist-bar", ProgressBar).display = False
        self.query_one("#hist-check", Static).update(
            f"[red]drift check failed[/red]: {escape(message)}")
        self.notify(f"drift check failed: {message}", severity="error", timeout=10)
        self.next_step("fix what the message says, then d again")
        self.refresh_bindings()

    def _checked(self, doc: dict[str, Any]) -> None:
        self.checking = False
        self.result = doc
        self.query_one("#hist-bar", ProgressBar).display = False
        self.query_one("#hist-check", Static).update(
            Group(*(hanging(line, 2 if k else 13) for k, line in enumerate(check_lines(doc)))))
        verdict = doc["verdict"]
        self.notify(f"{verdict}: RMS {doc['rmse_mm']:.4f} mm", title="Drift check",
                    severity="error" if verdict == "recalibrate" else "information",
                    timeout=6)
        self.next_step(VERDICT_ADVICE[verdict] if verdict != "ok" else
                       "the calibration holds; Esc goes back")
        self.refresh_bindings()
        self.load()

    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "stop":
            return self.checking
        # while the robot moves to the reference poses: only x (stop) and Ctrl+Q
        return not (self.checking and action in ("check", "make_current", "reload", "back"))

    def action_stop(self) -> None:
        run = self.run_
        if run is None:
            return
        run.collector.pause()

        def answered(yes: bool | None) -> None:
            if yes:
                run.stop()
            else:
                run.collector.resume()

        self.app.push_screen(ConfirmScreen(
            "Stop the drift check?", "It is paused while you decide; a stopped check gives "
            "no verdict and is not recorded."), answered)

    def action_back(self) -> None:
        self.app.pop_screen()
