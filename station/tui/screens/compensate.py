"""Compensation: the calibration applied to the robot's targets, previewed target by
target, then written (and, optionally, loaded onto the controller).

Needs the calibration and targets: a TARGETS.csv (joint targets or TCP poses with
confdata, as `station compensate` reads them), or the validation poses (written to a
TARGETS.csv beside the validation, so that the CLI can be given the same file). The tool
is the flange (tool0), the calibration's hook, or a tool frame typed as RAPID tooldata
(X,Y,Z[,QW,QX,QY,QZ] in tool0). The preview (`station.run.compensate.compensate_targets`
without an output folder: the step `station compensate` runs) lists per target the
correction at the flange, the largest joint correction, whether it is inside the
calibration's envelope and, for a target that is not compensated, why. A calibration
that fails the certificate's parameters rule is refused (the status says which parameters
and what to do) and a target whose correction is beyond the robot file's
[plausible_correction] is "implausible", not written: the screen has no override (only
`station compensate --force` has). `w` writes that
preview (`write_compensation`: compensated.csv, Compensated.mod and compensation.json)
into `<session>.compensation/` (never over an earlier one) and shows where; `l` loads the
module onto the controller through RWS, only in manual mode and after a yes.

The text fields take letters: `t` edits the targets file's path, `f` the tool frame;
Enter (or Esc) leaves the field and the keys act again.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from rich.markup import escape
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Horizontal, Vertical
from textual.widgets import DataTable, Footer, Header, Input, Label, Select, Static

from station import compensate as compensation
from station import run as steps
from station.errors import StationError
from station.tui.screens.confirm import ConfirmScreen
from station.tui.screens.step_screen import STEP_BINDINGS, StepScreen
from station.tui.sessions import beside_session
from station.tui.widgets.next_step import NextStep
from station.tui.widgets.notice_line import NoticeLine

TOOL_CHOICES = (("the flange (tool0)", "flange"), ("the calibration's hook", "hook"),
                ("a tool frame (f types it)", "frame"))
SOURCE_CHOICES = (("the validation poses", "validation"), ("a TARGETS.csv file", "file"))
REASON_WIDTH = 22


def compensation_dir(session_path: Path) -> Path:
    return session_path.with_name(session_path.stem + ".compensation")


def validation_targets_path(validation_json: Path) -> Path:
    """Where the validation poses go as a TARGETS.csv (beside the validation)."""
    return validation_json.with_name(validation_json.stem + ".targets.csv")


def figure(value: float, digits: int = 4) -> str:
    return "-" if value != value else f"{value:.{digits}f}"  # NaN: not computed


def preview_rows(rows: list[Any]) -> list[tuple[str, ...]]:
    """The table's rows: target, correction at the flange, largest joint correction,
    envelope, status (`station.run.compensate.TargetResult`s)."""
    envelope = {True: "inside", False: "OUTSIDE", None: "-"}
    return [(r.name, figure(r.correction_mm), figure(r.max_correction_deg, 3),
             envelope[r.in_envelope],
             r.status if r.compensated else f"NOT: {r.status.replace('_', ' ')}")
            for r in rows]


def counts_line(rows: list[Any]) -> str:
    done = sum(r.compensated for r in rows)
    outside = sum(r.in_envelope is False for r in rows)
    implausible = sum(r.status == "implausible" for r in rows)
    text = f"{len(rows)} targets: {done} compensated"
    if done < len(rows):
        text += f", {len(rows) - done} not (the highlighted row says why)"
    if implausible:
        text += (f"; {implausible} implausible (a correction no robot of its kind needs: "
                 "the calibration is wrong), not written")
    if outside:
        text += f"; {outside} outside the envelope (compensated, not measured there)"
    return text


class CompensationScreen(StepScreen):
    """See the module docstring."""

    TITLE = "Compensation"
    AUTO_FOCUS = "#comp-table"  # the keys act; a text field takes them only when edited
    STEP = "compensate"
    BINDINGS = [
        Binding("t", "edit('targets-path')", "Targets"),
        Binding("f", "edit('tool-frame')", "Tool frame", show=False),
        Binding("p", "preview", "Preview"),
        Binding("w", "write", "Write"),
        Binding("l", "load", "Load"),
        *STEP_BINDINGS,
        Binding("escape", "back", "Back"),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.preview: Any = None  # station.run.compensate.CompensationOutcome shown
        self.rows: list[Any] = []
        self.written: Path | None = None
        self.busy = False

    def compose(self) -> ComposeResult:
        yield Header(icon="")
        yield self.steps_line()
        with Vertical(id="comp-body"):
            yield Static("", id="comp-what")
            with Horizontal(classes="comp-row"):
                yield Label("Targets ", classes="inline-label")
                yield Select(SOURCE_CHOICES, allow_blank=False, compact=True,
                             value="validation" if self.app.state.validation else "file",
                             id="targets-from")
                yield Input(placeholder="TARGETS.csv path (t edits)", compact=True,
                            id="targets-path")
            with Horizontal(classes="comp-row"):
                yield Label("Tool    ", classes="inline-label")
                yield Select(TOOL_CHOICES, value="hook", allow_blank=False, compact=True,
                             id="tool")
                yield Input(placeholder="X,Y,Z[,QW,QX,QY,QZ] mm in tool0", compact=True,
                            id="tool-frame")
            yield Static("", id="comp-status")
            yield DataTable(id="comp-table", cursor_type="row", zebra_stripes=True)
            yield Static("", id="comp-reason")
        yield NextStep(id="next-step")
        yield NoticeLine(id="notice")
        yield Footer()

    def on_mount(self) -> None:
        state = self.app.state
        table = self.query_one("#comp-table", DataTable)
        table.add_columns("target", "flange mm", "max dq deg", "envelope", "status")
        name = beside_session(state.calibration_path, state.session_path)
        self.query_one("#comp-what", Static).update(
            f"Calibration: {escape(name)}. [b]Needs[/b] targets: a TARGETS.csv "
            "(q1..q6, or x,y,z,qw..qz,cf1,cf4,cf6,cfx) or the validation poses. "
            "[b]Gives[/b] compensated.csv and Compensated.mod (RAPID) in "
            f"{escape(beside_session(compensation_dir(state.session_path), state.session_path))}"
            "/; l loads the module onto the controller in manual mode.")
        self.query_one("#tool-frame", Input).display = False
        if state.validation is None:
            self.next_step("press t and type the path of a TARGETS.csv (Enter previews); "
                           "validate first (v) to use the validation poses")
        self.query_one("#targets-path", Input).display = state.validation is None
        table.focus()
        if state.validation is not None:
            self.action_preview()

    def next_step(self, text: str) -> None:
        self.query_one(NextStep).text = text

    def set_status(self, text: str) -> None:
        self.query_one("#comp-status", Static).update(text)

    # -- the fields --------------------------------------------------------------------------
    @on(Select.Changed, "#targets-from")
    def source_changed(self, event: Select.Changed) -> None:
        if not event.select.has_focus_within:  # set by the screen itself, not chosen
            return
        from_file = event.value == "file"
        self.query_one("#targets-path", Input).display = from_file
        if not from_file and self.app.state.validation is None:
            self.notify("no validation of this calibration yet: v runs one", severity="warning")
            return
        if from_file and not self.query_one("#targets-path", Input).value:
            self.action_edit("targets-path")
            return
        self.action_preview()

    @on(Select.Changed, "#tool")
    def tool_changed(self, event: Select.Changed) -> None:
        if not event.select.has_focus_within:
            return
        frame = event.value == "frame"
        self.query_one("#tool-frame", Input).display = frame
        if frame and not self.query_one("#tool-frame", Input).value:
            self.action_edit("tool-frame")
            return
        self.action_preview()

    @on(Input.Submitted)
    def field_done(self) -> None:
        self.query_one("#comp-table", DataTable).focus()
        self.action_preview()

    def action_edit(self, field_id: str) -> None:
        field = self.query_one(f"#{field_id}", Input)
        if field_id == "targets-path":
            self.query_one("#targets-from", Select).value = "file"
        field.display = True
        field.focus()
        self.next_step("type, then Enter to preview (Esc leaves the field)")

    def tool_spec(self) -> str | None:
        """The --tool of `station compensate` the fields mean."""
        choice = self.query_one("#tool", Select).value
        if choice == "frame":
            return self.query_one("#tool-frame", Input).value.strip() or None
        return None if choice == "flange" else str(choice)

    # -- preview, write, load ----------------------------------------------------------------
    def action_preview(self) -> None:
        if self.busy:
            return
        state = self.app.state
        source = self.query_one("#targets-from", Select).value
        path_text = self.query_one("#targets-path", Input).value.strip()
        if source == "file" and not path_text:
            self.notify("type the TARGETS.csv path first (t)", severity="warning")
            return
        if source == "validation" and state.validation is None:
            self.notify("no validation of this calibration yet: v runs one",
                        severity="warning")
            return
        if self.query_one("#tool", Select).value == "frame" and not self.tool_spec():
            self.notify("type the tool frame first (f)", severity="warning")
            return
        self.busy = True
        self.set_status("solving the calibrated inverse kinematics of every target ...")
        self.make_preview(source, Path(path_text) if path_text else None, self.tool_spec())

    @work(thread=True, exclusive=True, group="compensate", exit_on_error=False)
    def make_preview(self, source: str, path: Path | None, tool: str | None) -> None:
        app, state = self.app, self.app.state
        try:
            if source == "validation":
                session = Path(state.validation["session_path"])
                path = steps.write_joint_targets(validation_targets_path(state.validation_path),
                                                 steps.validation_targets(session))
            preview = steps.compensate_targets(
                state.calibration_path, path, tool,
                robot_serial=state.config.identity.robot_serial or None)
        except compensation.plausibility.ImplausibleCalibration as exc:
            app.call_from_thread(self._refused, str(exc))
            return
        except (StationError, Exception) as exc:
            app.call_from_thread(self._failed, str(exc))
            return
        app.call_from_thread(self._previewed, preview)

    def _refused(self, message: str) -> None:
        """The calibration fails the parameters rule: nothing to preview or write."""
        self._failed(message)
        self.next_step("recalibrate (r: Identify); this calibration is not applied here")

    def _failed(self, message: str) -> None:
        self.busy = False
        self.set_status(f"[red]{escape(message)}[/red]")
        self.notify(message, severity="error", timeout=10)
        self.refresh_bindings()

    def _previewed(self, preview: Any) -> None:
        self.busy = False
        self.preview = preview
        self.rows = list(preview.targets)
        self.written = None
        self.refresh_bindings()
        table = self.query_one("#comp-table", DataTable)
        table.clear()
        for row in preview_rows(self.rows):
            table.add_row(*row)
        targets = beside_session(Path(preview.targets_source), self.app.state.session_path)
        self.set_status(escape((f"{preview.warning}\n" if preview.warning else "")
                               + f"{targets}, TCP {preview.tool.source}: "
                               + counts_line(self.rows)))
        self.next_step("w writes compensated.csv and Compensated.mod (nothing is written "
                       "yet); ↑/↓ show each target's reason")
        self.refresh_bindings()

    @on(DataTable.RowHighlighted, "#comp-table")
    def row_highlighted(self, event: DataTable.RowHighlighted) -> None:
        if not 0 <= event.cursor_row < len(self.rows):
            return
        row = self.rows[event.cursor_row]
        text = row.reason or ("compensated: corrected joints and a robtarget in the module"
                              if row.compensated else row.status)
        self.query_one("#comp-reason", Static).update(f"[b]{escape(row.name)}[/b]: "
                                                      f"{escape(text)}")

    def action_write(self) -> None:
        if self.preview is None or self.busy:
            self.notify("preview the targets first (p)", severity="warning")
            return
        self.busy = True
        self.write(steps.free_output_dir(compensation_dir(self.app.state.session_path)))

    @work(thread=True, exclusive=True, group="compensate", exit_on_error=False)
    def write(self, out: Path) -> None:
        try:
            written = steps.write_compensation(self.preview, out)
        except (StationError, Exception) as exc:
            self.app.call_from_thread(self._failed, str(exc))
            return
        self.app.call_from_thread(self._written, out, written)

    def _written(self, out: Path, files: list[Path]) -> None:
        self.busy = False
        self.written = out
        self.app.state.compensation_dir = out
        names = ", ".join(p.name for p in files)
        where = beside_session(out, self.app.state.session_path)
        self.set_status(escape(f"wrote {where}/: {names} (in {out.parent}/)"))
        self.notify(f"{out.name}/", title="Compensation written", timeout=4)
        self.next_step("give Compensated.mod to the robot's program (l loads it through RWS "
                       "in manual mode); h on the certificate screen shows the history")
        self.refresh_steps()

    def action_load(self) -> None:
        if self.written is None:
            self.notify("write the compensation first (w)", severity="warning")
            return
        bench = self.app.bench
        if bench is None or bench.rws is None:
            self.notify("no controller connection: connect the devices on Setup (F2)",
                        severity="error")
            return
        self.check_mode(bench)

    @work(thread=True, exclusive=True, group="rws-load", exit_on_error=False)
    def check_mode(self, bench: Any) -> None:
        try:
            refusal = steps.program_load_refusal(bench.rws)
        except (StationError, Exception) as exc:
            self.app.call_from_thread(self.notify, f"controller: {exc}", severity="error")
            return
        self.app.call_from_thread(self._ask_load, refusal)

    def _ask_load(self, refusal: str) -> None:
        if refusal:
            self.notify(refusal, severity="warning", timeout=10)
            return
        module = self.written / "Compensated.mod"

        def answered(yes: bool | None) -> None:
            if yes:
                self.load_module(module)

        self.app.push_screen(ConfirmScreen(
            "Load Compensated.mod onto the controller?",
            "The module goes into the robot's task (replacing a module of the same name). "
            "Check the program's moves at reduced speed before running it in AUTO."),
            answered)

    @work(thread=True, exclusive=True, group="rws-load", exit_on_error=False)
    def load_module(self, module: Path) -> None:
        try:
            where = steps.load_program_module(self.app.bench.rws, module, notify=lambda text: (
                self.app.call_from_thread(self.notify, text, title="Controller", timeout=10)))
        except (StationError, Exception) as exc:
            self.app.call_from_thread(self.notify, f"not loaded: {exc}", severity="error",
                                      timeout=10)
            return
        self.app.call_from_thread(self.notify, f"{module.name} loaded into {where}",
                                  title="Controller", timeout=6)

    # -- keys --------------------------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if action == "preview":  # a change of the fields previews again by itself
            return self.preview is None
        if action == "write":
            return self.preview is not None and not self.busy
        if action == "load":
            return self.written is not None
        return super().check_action(action, parameters)

    def action_back(self) -> None:
        if isinstance(self.focused, Input):  # Esc leaves a text field first
            self.query_one("#comp-table", DataTable).focus()
            return
        self.app.pop_screen()
