"""Validation after identification: fresh poses, compensated and uncompensated, measured.

Needs the calibration and the robot (the devices the setup connected; the robot moves
unattended, StationMove); gives `<session>.validation.json`, which the certificate takes
as its validation section. The operator types the number of fresh poses and starts (F5
or Enter); the screen runs the validation step (`station.run.validate.run_validation`, as
`station validate` does) on the devices the setup connected: the calibration checked
against the cell's robot, the poses chosen inside its envelope, both passes collected
into `<session>.validation.h5` with the collection's procedure, the figures written. A
new validation never replaces an earlier one (`free_validation_paths`). `n` edits the
number of poses (Enter runs, Esc keeps it): the field takes the keys only then. Progress
is pose k of N; `x` stops the run (paused while asked). The result is the before/after
table (and, on the virtual cell, the true 3D error).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from rich.markup import escape
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Footer, Header, Input, Label, ProgressBar, Static

from station import run as steps
from station.collect.events import DeviceFailed, Progress, Rejected, Skipped
from station.tui.screens.confirm import ConfirmScreen
from station.tui.screens.step_screen import STEP_BINDINGS, StepScreen
from station.tui.sessions import beside_session
from station.tui.widgets.next_step import NextStep
from station.tui.widgets.notice_line import NoticeLine


def validation_paths(session_path: Path, number: int = 1) -> tuple[Path, Path]:
    """(V.json, V.h5) next to the calibration session: <session>.validation.json, then
    <session>.validation-2.json ... for later runs."""
    stem = session_path.stem + ".validation" + ("" if number == 1 else f"-{number}")
    return session_path.with_name(stem + ".json"), session_path.with_name(stem + ".h5")


def free_validation_paths(session_path: Path) -> tuple[Path, Path]:
    """The first (V.json, V.h5) pair beside the session neither of which exists: a new
    validation never replaces an earlier one (of this calibration or the one before)."""
    number = 1
    while any(p.exists() for p in validation_paths(session_path, number)):
        number += 1
    return validation_paths(session_path, number)


def result_rows(doc: dict[str, Any]) -> list[tuple[str, ...]]:
    rows = []
    for which in ("uncompensated", "compensated"):
        f = doc[which]
        rp = f["repeatability_mm"]
        rows.append((which, f"{f['rmse_mm']:.4f}", f"{f['mean_abs_mm']:.4f}",
                     f"{f['max_mm']:.4f}", "-" if rp is None else f"{rp:.4f}"))
    return rows


def summary_lines(doc: dict[str, Any]) -> list[str]:
    """What the table's figures mean, and the virtual cell's true error (plain text)."""
    lines = [f"{doc['n_poses']} fresh poses: measured minus expected cable length, mm"]
    truth = doc.get("truth_3d_mm")
    if truth:
        lines.append(f"virtual cell, true 3D hook error: uncompensated "
                     f"{truth['uncompensated']['rmse_mm']:.4f} mm, compensated "
                     f"{truth['compensated']['rmse_mm']:.4f} mm RMSE")
    lines.append("orientation comes from the kinematic model: a single cable does not "
                 "measure it")
    return lines


def earlier_validation(calibration_path: Path | None, session_path: Path
                       ) -> tuple[dict[str, Any], Path] | None:
    """(V.json's content, its path) of the newest validation beside the session that
    validated this very calibration (the same digest), else None."""
    number, found = 1, None
    while True:
        out_json, session = validation_paths(session_path, number)
        if not out_json.exists() and not session.exists():
            break
        if steps.validation_session_for(calibration_path, out_json, session) is not None:
            found = out_json
        number += 1
    if found is None:
        return None
    try:
        return json.loads(found.read_text(encoding="utf-8")), found
    except (OSError, ValueError):
        return None


class ValidationScreen(StepScreen):
    """See the module docstring."""

    TITLE = "Validation"
    AUTO_FOCUS = "#val-table"  # the keys act; a text field takes them only when edited
    STEP = "validate"
    BINDINGS = [
        Binding("f5", "run", "Run"),
        Binding("n", "edit_poses", "Poses"),
        Binding("x", "stop", "Stop"),
        *STEP_BINDINGS,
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
        yield self.steps_line()
        with Vertical(id="validate-body"):
            yield Static("", id="val-calibration")
            with Horizontal(id="val-options"):
                yield Label("Fresh poses ", classes="inline-label")
                yield Input("30", id="val-n", restrict=r"[0-9]*", max_length=4, compact=True)
            yield ProgressBar(total=1, show_eta=False, id="val-bar")
            yield Static("", id="val-status")
            yield DataTable(id="val-table", cursor_type="none", zebra_stripes=True)
            yield Static("", id="val-summary")
        yield NextStep(id="next-step")
        yield NoticeLine(id="notice")
        yield Footer()

    def on_mount(self) -> None:
        state = self.app.state
        table = self.query_one("#val-table", DataTable)
        table.add_columns("targets", "RMSE, mm", "mean |e|", "max", "repeatability")
        table.focus()  # letter keys act; n edits the pose count
        self.query_one("#val-bar", ProgressBar).display = False
        name = beside_session(state.calibration_path, state.session_path)
        self.query_one("#val-calibration", Static).update(
            f"Calibration: {escape(name)}. [b]Needs[/b] the robot: it moves to fresh "
            "poses inside the calibration's envelope, first to the compensated joints, then "
            "to the uncompensated ones. [b]Gives[/b] the error at those poses, the "
            "certificate's validation section.")
        if state.validation is not None:
            self.show_result(state.validation)
            self.next_step("this calibration is validated: c writes its certificate (F5 "
                           "runs the validation again)")
        else:
            self.set_status("F5 starts the validation run (the robot moves unattended)")
            self.next_step("F5 runs it on the fresh poses above (n changes their number)")
            if state.session_path is not None:
                self.look_for_earlier()

    @work(thread=True, exclusive=True, group="validate-earlier", exit_on_error=False)
    def look_for_earlier(self) -> None:
        state = self.app.state
        found = earlier_validation(state.calibration_path, state.session_path)
        if found is not None:
            self.app.call_from_thread(self._earlier, *found)

    def _earlier(self, doc: dict[str, Any], path: Path) -> None:
        state = self.app.state
        state.validation, state.validation_path = doc, path
        self.show_result(doc)
        self.set_status("this calibration was validated before (its V.json is beside the "
                        "session)")
        self.next_step("c writes the certificate with this validation")
        self.refresh_steps()

    @on(Input.Submitted, "#val-n")
    def submitted(self) -> None:
        self.action_run()

    def action_edit_poses(self) -> None:
        """The pose count takes the keys until Enter (which runs) or Esc."""
        self.query_one("#val-n", Input).focus()
        self.next_step("type the number of fresh poses, then Enter runs (Esc: keep it)")

    def set_status(self, text: str) -> None:
        self.query_one("#val-status", Static).update(text)

    def next_step(self, text: str) -> None:
        self.query_one(NextStep).text = text

    # -- running -----------------------------------------------------------------------------
    def action_run(self) -> None:
        state, app = self.app.state, self.app
        if self.running:
            return
        if state.calibration_path is None or state.session_path is None:
            self.notify("identify first", severity="warning")
            return
        if not app.robot_ready or app.bench.devices.station_mover is None:
            self.notify("the validation moves the robot: connect the devices in setup, with "
                        "RAPID running (StationMove)", severity="error", timeout=8)
            return
        text = self.query_one("#val-n", Input).value or "0"
        n = int(text)
        if n < 3:
            self.notify("a validation needs at least 3 poses", severity="error")
            return
        self.running = True
        self.query_one("#val-table", DataTable).focus()  # the keys act again (x stops)
        self.set_status(f"choosing {n} fresh poses and compensating them ...")
        self.next_step("the robot will move: keep clear of the cell (x stops)")
        self.refresh_bindings()
        self.validate(n)

    @work(thread=True, exclusive=True, group="validate", exit_on_error=False)
    def validate(self, n: int) -> None:
        app, state = self.app, self.app.state
        out_json, session_path = free_validation_paths(state.session_path)
        request = steps.ValidationRequest(calibration=state.calibration_path, cell=state.config,
                                    sim=app.sim_request(), n_poses=n, operator=state.operator,
                                    given=steps.OpenCell(app.bench.devices, state.cell))
        try:
            doc = steps.run_validation(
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
                self.set_status(f"measurement {done} of {self.total} (each fresh pose twice, "
                                f"compensated and as commanded, and repeat visits): the robot "
                                f"moves unattended")
            case Rejected() | Skipped() | DeviceFailed():
                self.notify(f"{event.kind}: {event.message}", severity="warning", timeout=5)

    def _failed(self, message: str) -> None:
        self.running = False
        self.query_one("#val-bar", ProgressBar).display = False
        self.set_status(f"[red]validation failed[/red]: {escape(message)}")
        self.notify(f"validation failed: {message}", severity="error", timeout=10)
        self.next_step("fix what the message says, then F5 again (Esc: back)")
        self.refresh_bindings()

    def _done(self, doc: dict[str, Any], out_json: Path) -> None:
        self.running = False
        self.query_one("#val-bar", ProgressBar).display = False
        state = self.app.state
        state.validation, state.validation_path = doc, out_json
        self.show_result(doc)
        self.set_status(f"done; wrote {escape(beside_session(out_json, state.session_path))}")
        self.notify(out_json.name, title="Validation written", timeout=4)
        self.next_step("c writes the certificate with this validation, k compensates targets")
        self.refresh_steps()

    def show_result(self, doc: dict[str, Any]) -> None:
        self.doc = doc
        table = self.query_one("#val-table", DataTable)
        table.clear()
        for row in result_rows(doc):
            table.add_row(*row)
        self.query_one("#val-summary", Static).update(escape("\n".join(summary_lines(doc))))

    # -- keys --------------------------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "stop":
            return self.running
        if self.running and action in ("run", "step", "back", "edit_poses"):
            return False  # the robot moves: only x (stop) and Ctrl+Q until it is done
        return super().check_action(action, parameters)

    def action_stop(self) -> None:
        run = self.run_
        if run is None:
            return
        run.collector.pause()

        def answered(yes: bool | None) -> None:
            if yes:
                run.stop()
                self.set_status("stopping after the current pose ...")
            else:
                run.collector.resume()

        self.app.push_screen(ConfirmScreen(
            "Stop the validation?", "It is paused while you decide. Its session stays "
            "incomplete and gives no figures; run it again later."), answered)

    def action_back(self) -> None:
        if isinstance(self.focused, Input):  # Esc leaves the field first
            self.query_one("#val-table", DataTable).focus()
            self.next_step("F5 runs the validation (n changes the number of poses)")
            return
        if self.running:
            self.notify("the validation is running (x stops it)", severity="warning")
            return
        self.app.pop_screen()
