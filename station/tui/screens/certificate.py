"""Certificate: write certificate.pdf and certificate.json for the session and the
calibration just identified, and show the verdict with every rule it rests on.

The run layer's certify step (`station.run.certify.certify`) reruns the identification
to prove it reproduces, takes the validation screen's run of this calibration as the
validation section, renders the PDF and records the certificate in the history; its
stages are shown as they pass. The calibration file shown must still hold the calibration
(`station.run.certify.check_calibration_file`, as every consumer checks it). The verdict
(PASS / FAIL / INCOMPLETE, `station.certificate.verdict`) is shown rule by rule, each with
its figure and, for a rule that does not hold, what to do about it (an INCOMPLETE
certificate says that the validation is missing and that `v` runs it). `o` opens the PDF
with the system viewer where there is one. A certificate already in the folder is
archived (moved into its archived/ folder) only after the operator says yes; it is never
overwritten.
"""

from __future__ import annotations

import datetime as dt
import time
from pathlib import Path
from typing import Any

from rich.console import Group
from rich.markup import escape
from rich.text import Text
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.widgets import Footer, Header, Static

from station import certificate as certificates
from station import run as steps
from station.errors import StationError
from station.tui.screens.confirm import ConfirmScreen
from station.tui.screens.step_screen import STEP_BINDINGS, StepScreen
from station.tui.screens.validate import earlier_validation
from station.tui.sessions import beside_session, shown_path
from station.tui.viewer import open_with_viewer
from station.tui.widgets.hanging import hanging
from station.tui.widgets.next_step import NextStep
from station.tui.widgets.notice_line import NoticeLine
from station.tui.widgets.stage_list import StageList

# What to do about a rule that does not hold (held False), or cannot be judged (None).
ADVICE = {
    "identity": "enter what is missing on Setup (operator, serial numbers) and collect "
                "again: the session records who and what was calibrated",
    "parameters": "check the cell file's geometry (anchor, hook, cable zero) and the robot "
                  "model, then collect again; see the Parameters tab",
    "cv_rmse": "look for bad poses on the Residuals tab, check the cable, the hook and "
               "the fixture, then collect again (more poses help)",
    "validation": "the compensated error at fresh poses is above the limit: check the "
                  "set-up, identify again and validate again",
}
NO_VALIDATION = "press v to validate the calibration on fresh poses, then w again"


def certificate_dir(session_path: Path) -> Path:
    return session_path.with_name(session_path.stem + ".certificate")


LABEL_WIDTH = 13  # "Calibration  ": the values' column


def labelled(lines: list[str]) -> Any:
    """Label-and-value lines (markup) with the values' continuation lines under the
    values; a rule's advice (indented by 4) wraps under itself."""
    blocks = []
    for line in lines:
        plain = Text.from_markup(line).plain
        if plain.startswith("    "):  # a rule's advice
            blocks.append(hanging(line, 6))
        elif plain[:1] in ("✔", "✖"):  # a rule: under its words, past the outcome
            blocks.append(hanging(line, 11))
        else:
            blocks.append(hanging(line, LABEL_WIDTH))
    return Group(*blocks)


def rule_lines(acceptance: dict[str, Any]) -> list[str]:
    """The verdict's rules as markup lines: outcome, the rule's figure, and what to do."""
    verdict = certificates.verdict
    lines = []
    for rule in acceptance.get("rules") or []:
        outcome = verdict.outcome_text(rule)
        colour = "green" if rule["held"] is True else "red" if rule["held"] is False \
            and rule["id"] != "identity" else "yellow"
        lines.append(f"[{colour}]{'✔' if rule['held'] is True else '✖'} {outcome:<8}[/{colour}]"
                     f" [b]{escape(rule['id'])}[/b]: {escape(verdict.shown_detail(rule))}")
        if rule["held"] is not True:
            todo = NO_VALIDATION if rule["id"] == "validation" and rule["held"] is None \
                else ADVICE.get(rule["id"], "")
            if todo:
                lines.append(f"    [yellow]→[/yellow] {escape(todo)}")
    return lines


def find_validation(state: Any) -> None:
    """A validation of this calibration written before (by the TUI before a restart, or
    `station validate --out <session>.validation.json`) becomes the state's, as the
    validation screen finds it: the same calibration digest, or nothing."""
    if state.validation is not None or state.session_path is None \
            or state.calibration_path is None:
        return
    found = earlier_validation(state.calibration_path, state.session_path)
    if found is not None:
        state.validation, state.validation_path = found


def find_certificate(state: Any, out_dir: Path | None) -> None:
    """A certificate of this calibration already in the session's certificate folder (the
    TUI's before a restart, or `station certify S.h5 --out <session>.certificate`) becomes
    the state's: the same calibration digest, or nothing (a wrong or edited file is left
    for `w` to refuse or archive)."""
    if state.certificate is not None or state.calibration is None or out_dir is None:
        return
    json_path = Path(out_dir) / "certificate.json"
    if not json_path.is_file():
        return
    try:
        cert = certificates.read_certificate(json_path)
    except StationError:
        return
    if (cert.get("calibration") or {}).get("digest") in set(state.calibration.digests):
        state.certificate = certificates.Issued(json_path, json_path.with_name("certificate.pdf"),
                                                cert)


class CertificateScreen(StepScreen):
    """See the module docstring."""

    TITLE = "Certificate"
    STEP = "certify"
    BINDINGS = [
        Binding("w", "write", "Write"),
        Binding("o", "open_pdf", "Open PDF"),
        *STEP_BINDINGS,
        Binding("h", "history", "History"),
        Binding("escape", "back", "Back"),
    ]

    def __init__(self, *, out_dir: Path | None = None) -> None:
        super().__init__()
        self.out_dir = out_dir
        self.writing = False

    def compose(self) -> ComposeResult:
        yield Header(icon="")
        yield self.steps_line()
        with VerticalScroll(id="cert-body"):
            yield Static("", id="cert-what")
            yield StageList(clock=not self.app.state.options.frozen_clock, id="cert-stages")
            yield Static("", id="cert-result")
        yield NextStep(id="next-step")
        yield NoticeLine(id="notice")
        yield Footer()

    def on_mount(self) -> None:
        state = self.app.state
        if self.out_dir is None and state.session_path is not None:
            self.out_dir = certificate_dir(state.session_path)
        find_validation(state)
        find_certificate(state, self.out_dir)
        self.query_one("#cert-what", Static).update(labelled(self.what_lines()))
        if state.certificate is not None:
            self.show(state.certificate)
        else:
            self.next_step("press w to write the certificate (PDF and JSON)"
                           + ("" if state.validation is not None else
                              "; without a validation its verdict is INCOMPLETE (v first)"))

    def what_lines(self) -> list[str]:
        """What the certificate is made of (the files are the session's, by suffix)."""
        state = self.app.state
        cal = state.calibration
        folder = state.session_path.parent if state.session_path is not None else Path(".")
        session_name = state.session_path.name if state.session_path else "-"
        lines = [f"[b]Session[/b]      {escape(session_name)}",
                 f"{'':13}in {escape(str(folder))}/"]
        if cal is not None:
            cv = cal.metrics.get("cv") or {}
            lines.append(f"[b]Calibration[/b]  {cal.method}, model {cal.model}, {cal.n_poses} "
                         f"poses, cross-validated RMSE {cv.get('rmse_mm', float('nan')):.4f} "
                         "mm (the session's .calibration.json)")
        if state.validation is not None:
            v = state.validation
            lines.append(f"[b]Validation[/b]   {v['n_poses']} fresh poses, compensated "
                         f"{v['compensated']['rmse_mm']:.4f} mm RMSE "
                         f"({escape(beside_session(state.validation_path, state.session_path))})")
        else:
            lines.append("[b]Validation[/b]   [yellow]none yet[/yellow]: the verdict cannot be "
                         "PASS without one (v validates)")
        lines.append("[b]Writes to[/b]    the session's .certificate/: certificate.pdf, "
                     "certificate.json, calibration.json; recorded in the history")
        return lines

    def next_step(self, text: str) -> None:
        self.query_one(NextStep).text = text

    # -- writing -----------------------------------------------------------------------------
    def action_write(self) -> None:
        state = self.app.state
        if self.writing:
            return
        if state.calibration is None or state.session_path is None:
            self.notify("identify the session first", severity="error")
            return
        if self.out_dir is not None and (self.out_dir / "certificate.json").exists():
            question = ConfirmScreen(
                "Write a new certificate?",
                f"{escape(self.out_dir.name)}/ already holds a certificate.pdf and "
                f"certificate.json; writing again moves them into {escape(self.out_dir.name)}"
                "/archived/ first (a certificate is never overwritten).")
            self.app.push_screen(question, self._replace_answered)
            return
        self._start_writing(overwrite=False)

    def _replace_answered(self, yes: bool | None) -> None:
        if yes:
            self._start_writing(overwrite=True)
        else:
            self.notify("the certificate was kept as it was", timeout=4)

    def _start_writing(self, *, overwrite: bool) -> None:
        state = self.app.state
        self.writing = True
        self.query_one(StageList).reset()
        self.query_one(StageList).display = True
        self.query_one("#cert-what", Static).display = True
        self.query_one("#cert-result", Static).update("")
        self.next_step("writing the certificate (its stages above) ...")
        self.refresh_bindings()
        self.write(state.session_path, state.calibration, state.identify_settings, self.out_dir,
                   overwrite)

    @work(thread=True, exclusive=True, group="certificate", exit_on_error=False)
    def write(self, session_path: Path, cal: Any, settings: Any, out_dir: Path,
              overwrite: bool = False) -> None:
        app, state = self.app, self.app.state
        started = time.monotonic()
        when = dt.datetime(2026, 1, 1, tzinfo=dt.UTC) if state.options.frozen_clock else None
        stages = self.query_one(StageList)
        try:
            registry = (None if state.config is None
                        else steps.registry_location(None, state.config))
            validation = None
            if state.validation_path is not None:  # this calibration's validation run
                validation = steps.validation_session_for(
                    state.calibration_path, state.validation_path,
                    Path(state.validation["session_path"]))
            issued = steps.certify.certify(session_path, cal, settings, out_dir, issued=when,
                             registry=registry, validation_session=validation,
                             overwrite=overwrite, calibration_file=state.calibration_path,
                             progress=lambda text: app.call_from_thread(stages.begin, text))
        except (StationError, Exception) as exc:
            app.call_from_thread(self._failed, str(exc))
            return
        app.call_from_thread(self._done, issued, time.monotonic() - started)

    def _failed(self, message: str) -> None:
        self.writing = False
        self.query_one(StageList).finish()
        self.query_one("#cert-result", Static).update(
            f"[red]the certificate was not written[/red]: {escape(message)}")
        self.notify(f"certificate not written: {message}", severity="error", timeout=12)
        self.next_step("fix the problem above and press w again")
        self.refresh_bindings()

    def _done(self, issued: Any, elapsed_s: float) -> None:
        self.writing = False
        self.query_one(StageList).finish()
        self.app.state.certificate = issued
        self.show(issued)
        if not self.app.state.options.frozen_clock:
            self.notify(f"written in {elapsed_s:.1f} s", title="Certificate", timeout=4)
        self.refresh_steps()

    def show(self, issued: Any) -> None:
        cert = issued.certificate
        acc = cert.get("acceptance", {})
        verdict = issued.verdict
        colour = {"PASS": "green", "FAIL": "red"}.get(verdict, "yellow")  # yellow: INCOMPLETE
        value = acc.get("value_mm")
        threshold = acc.get("threshold_mm")
        lines = [
            f"[b]Certificate[/b]  {escape(issued.certificate_id)}",
            f"[b]Verdict[/b]      [b][{colour}]{verdict}[/{colour}][/b]  "
            + (f"cross-validated RMSE {value:.4f} mm, limit {threshold:.4f} mm"
               if value is not None and threshold is not None else ""),
            *rule_lines(acc),
            f"[b]Written to[/b]   "
            f"{escape(beside_session(issued.pdf_path.parent, self.app.state.session_path))}"
            f"/: {escape(issued.pdf_path.name)} (o opens it), {escape(issued.json_path.name)} "
            "(the same, machine-readable)",
        ]
        if issued.archived:  # archived/<UTC time>/ in the certificate's folder
            moved = issued.archived[0][1].parent
            lines.append(f"[b]Archived[/b]     the certificate it replaces: "
                         f"{escape(moved.parent.name)}/{escape(moved.name)}/ in the folder above")
        if issued.registry_id is not None:
            where = shown_path(issued.registry_shown.removesuffix(f", entry {issued.registry_id}"))
            lines.append(f"[b]History[/b]      {escape(where)}, entry {issued.registry_id}  "
                         "(h shows it)")
        self.query_one("#cert-result", Static).update(labelled(lines))
        # the verdict is what the operator reads now: what went in and the stages make room
        self.query_one("#cert-what", Static).display = False
        self.query_one(StageList).display = False
        self.query_one("#cert-body", VerticalScroll).scroll_home(animate=False)
        if verdict == "PASS":
            self.next_step("print or send the PDF; k compensates the robot's targets, h shows "
                           "the robot's history")
        elif acc.get("failed") == [] and acc.get("incomplete") == ["validation"]:
            self.next_step("the certificate is INCOMPLETE: validation is missing. Press v to "
                           "validate on fresh poses, then w to write it again")
        else:
            self.next_step(f"the verdict is {verdict}: see what to do under each rule")

    # -- keys --------------------------------------------------------------------------------
    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if self.writing and action in ("write", "step", "back", "history"):
            return False
        if action == "open_pdf":
            return self.app.state.certificate is not None
        return super().check_action(action, parameters)

    def action_open_pdf(self) -> None:
        issued = self.app.state.certificate
        if issued is not None:
            self.open_pdf(issued.pdf_path)

    @work(thread=True, exclusive=True, group="viewer", exit_on_error=False)
    def open_pdf(self, path: Path) -> None:
        try:
            viewer = open_with_viewer(path)
        except StationError as exc:
            self.app.call_from_thread(self.notify, str(exc), severity="warning", timeout=10)
            return
        self.app.call_from_thread(self.notify, f"{viewer} {path.name}", title="Opened",
                                  timeout=4)

    def action_history(self) -> None:
        self.app.open_history()

    def action_back(self) -> None:
        self.app.pop_screen()
