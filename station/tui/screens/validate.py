"""Validation after identification: fresh poses, compensated and uncompensated, measured.

The operator types the number of fresh poses and starts (F5 or Enter); the screen runs the
validation step (`station.run.validate.run_validation`, as `station validate` does) on the
devices the setup connected (the robot moves unattended, StationMove): the calibration is
checked (robot model and serial), the poses chosen, both passes collected into
`<session>.validation.h5` with the collection's procedure, and the figures written to
`<session>.validation.json`. Progress is pose k of N; the result is the
before/after table (and, on the virtual cell, the true 3D error).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.screen import Screen
from textual.widgets import DataTable, Footer, Header, Input, Label, ProgressBar, Static

from station.collect.events import DeviceFailed, Progress, Rejected, Skipped


def validation_paths(session_path: Path) -> tuple[Path, Path]:
    """(V.json, V.h5) next to the calibration session."""
    stem = session_path.stem + ".validation"
    return session_path.with_name(stem + ".json"), session_path.with_name(stem + ".h5")


def result_rows(doc: dict[str, Any]) -> list[tuple[str, ...]]:
    rows = []
    for which in ("uncompensated", "compensated"):
        f = doc[which]
        rp = f["repeatability_mm"]
        rows.append((which, f"{f['rmse_mm']:.4f}", f"{f['mean_abs_mm']:.4f}",
                     f"{f['max_mm']:.4f}", "-" if rp is None else f"{rp:.4f}"))
    return rows


class ValidationScreen(Screen):
    """See the module docstring."""

    TITLE = "Validation"
    BINDINGS = [
        Binding("f5", "run", "Run"),  # the pose-count field has the focus: no letter keys
        Binding("escape", "back", "Back"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.running = False
        self.run_: Any = None  # the CollectionRun while collecting
        self.doc: dict[str, Any] | None = None
        self.total = 0

    def compose(self) -> ComposeResult:
        yield Header(icon="")
        with Vertical(id="validate-body"):
            yield Static("", id="val-calibration")
            with Horizontal(id="val-options"):
                yield Label("Fresh poses ", classes="inline-label")
                yield Input("30", id="val-n", restrict=r"[0-9]*", max_length=4)
            with Horizontal(id="val-progress"):
                yield ProgressBar(total=1, show_eta=False, id="val-bar")
                yield Static("", id="val-status")
            yield DataTable(id="val-table", cursor_type="none", zebra_stripes=True)
            yield Static("", id="val-summary")
        yield Footer()

    def on_mount(self) -> None:
        state = self.app.state
        table = self.query_one("#val-table", DataTable)
        table.add_columns("targets", "RMSE, mm", "mean |e|", "max", "repeatability")
        self.query_one("#val-bar", ProgressBar).display = False
        name = state.calibration_path.name if state.calibration_path else "-"
        self.query_one("#val-calibration", Static).update(
            f"Calibration [b]{escape(name)}[/b]: the robot moves to fresh poses inside its "
            "envelope, first to the compensated joints, then to the uncompensated ones")
        self.set_status("F5 or Enter starts the validation run (the robot moves unattended)")

    def on_input_submitted(self, event: Input.Submitted) -> None:
        self.action_run()

    def set_status(self, text: str) -> None:
        self.query_one("#val-status", Static).update(text)

    # -- running -----------------------------------------------------------------------------
    def action_run(self) -> None:
        state, app = self.app.state, self.app
        if self.running:
            return
        if state.calibration_path is None or state.session_path is None:
            self.notify("identify first", severity="warning")
            return
        bench = app.bench
        if bench is None or bench.devices.station_mover is None:
            self.notify("the validation moves the robot: connect the devices in setup, with "
                        "RAPID running (StationMove)", severity="error", timeout=8)
            return
        if app.collecting:
            self.notify("a collection is running", severity="error")
            return
        text = self.query_one("#val-n", Input).value or "0"
        n = int(text)
        if n < 3:
            self.notify("a validation needs at least 3 poses", severity="error")
            return
        self.running = True
        self.set_status(f"choosing {n} fresh poses and compensating them ...")
        self.validate(n)

    @work(thread=True, exclusive=True, group="validate", exit_on_error=False)
    def validate(self, n: int) -> None:
        from station.run.collection import OpenCell
        from station.run.validate import ValidationRequest, run_validation

        app, state = self.app, self.app.state
        out_json, session_path = validation_paths(state.session_path)
        request = ValidationRequest(calibration=state.calibration_path, cell=state.config,
                                    sim=app.sim_request(), n_poses=n, operator=state.operator,
                                    given=OpenCell(app.bench.devices, state.cell))
        try:
            doc = run_validation(
                request, out_json, session_path,
                report=lambda line: app.call_from_thread(self.set_status, escape(line)),
                subscribers=[lambda event: app.call_from_thread(self._event, event)],
                on_run=lambda run: app.call_from_thread(self._started, run))
        except Exception as exc:  # StationError and device errors: said on screen
            app.call_from_thread(self._failed, str(exc))
            return
        finally:
            self.run_ = None
        app.call_from_thread(self._done, doc, out_json)

    def _started(self, run: Any) -> None:
        self.run_ = run
        self.total = len(run.plan)
        bar = self.query_one("#val-bar", ProgressBar)
        bar.update(total=self.total, progress=0)
        bar.display = True

    def _event(self, event: Any) -> None:
        match event.payload:
            case Progress(done=done):
                self.query_one("#val-bar", ProgressBar).update(progress=done)
                self.set_status(f"pose {done} of {self.total}")
            case Rejected() | Skipped() | DeviceFailed():
                self.notify(f"{event.kind}: {event.message}", severity="warning", timeout=5)

    def _failed(self, message: str) -> None:
        self.running = False
        self.set_status(f"[red]validation failed[/red]: {escape(message)}")
        self.notify(f"validation failed: {message}", severity="error", timeout=10)

    def _done(self, doc: dict[str, Any], out_json: Path) -> None:
        self.running = False
        self.doc = doc
        table = self.query_one("#val-table", DataTable)
        table.clear()
        for row in result_rows(doc):
            table.add_row(*row)
        lines = [f"{doc['n_poses']} fresh poses: measured minus expected cable length, mm"]
        truth = doc.get("truth_3d_mm")
        if truth:
            lines.append(
                f"virtual cell, true 3D hook error: uncompensated "
                f"{truth['uncompensated']['rmse_mm']:.4f} mm, compensated "
                f"{truth['compensated']['rmse_mm']:.4f} mm RMSE")
        lines.append("orientation comes from the kinematic model: a single cable does not "
                     "measure it")
        self.query_one("#val-summary", Static).update("\n".join(lines))
        self.set_status(f"done; wrote {escape(out_json.name)}")
        self.notify(out_json.name, title="Validation written", timeout=4)

    def action_back(self) -> None:
        if self.running:
            self.notify("the validation is running", severity="warning")
            return
        self.app.pop_screen()
