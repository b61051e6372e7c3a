"""Certificate: write certificate.pdf and certificate.json for the session and the
calibration just identified (the certify step, `station.run.certify.certify`, which reruns
the identification to prove it reproduces, records the certificate in the registry and
adds the validation screen's run of this calibration), and show where they went. A
certificate already in the folder is replaced only after the operator says yes.
"""

from __future__ import annotations

import datetime as dt
import time
from pathlib import Path
from typing import Any

from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Vertical
from textual.screen import Screen
from textual.widgets import Footer, Header, ProgressBar, Static

from station.errors import StationError


def certificate_dir(session_path: Path) -> Path:
    return session_path.with_name(session_path.stem + ".certificate")


class CertificateScreen(Screen):
    """See the module docstring."""

    TITLE = "Certificate"
    BINDINGS = [
        Binding("w", "write", "Write certificate"),
        Binding("escape", "back", "Back"),
    ]

    def __init__(self, *, out_dir: Path | None = None) -> None:
        super().__init__()
        self.out_dir = out_dir
        self.writing = False

    def compose(self) -> ComposeResult:
        yield Header(icon="")
        with Vertical(id="cert-body"):
            yield Static("", id="cert-what")
            yield ProgressBar(total=None, show_eta=False, show_percentage=False, id="cert-bar")
            yield Static("", id="cert-result")
            yield Static("", id="next-step", classes="next-step")
        yield Footer()

    def on_mount(self) -> None:
        state = self.app.state
        if self.out_dir is None and state.session_path is not None:
            self.out_dir = certificate_dir(state.session_path)
        cal = state.calibration
        folder = state.session_path.parent if state.session_path is not None else Path(".")
        session_name = state.session_path.name if state.session_path else "-"
        lines = [f"[b]Folder[/b]       {escape(str(folder))}/",
                 f"[b]Session[/b]      {escape(session_name)}"]
        if cal is not None:
            cv = cal.metrics.get("cv") or {}
            name = state.calibration_path.name if state.calibration_path else "-"
            lines += [
                f"[b]Calibration[/b]  {escape(name)}",
                f"             {cal.method}, model {cal.model}, {cal.n_poses} poses, "
                f"cross-validated RMSE {cv.get('rmse_mm', float('nan')):.4f} mm",
            ]
        lines.append(f"[b]Writes to[/b]    {escape(self.out_dir.name if self.out_dir else '-')}/")
        self.query_one("#cert-what", Static).update("\n".join(lines))
        self.query_one("#cert-bar", ProgressBar).display = False
        if state.certificate is not None:
            self.show(state.certificate)
        else:
            self.next_step("press w to write the certificate (PDF and JSON)")

    def next_step(self, text: str) -> None:
        self.query_one("#next-step", Static).update(f"[b]Next:[/b] {text}")

    def action_write(self) -> None:
        state = self.app.state
        if self.writing:
            return
        if state.calibration is None or state.session_path is None:
            self.notify("identify the session first", severity="error")
            return
        if self.out_dir is not None and (self.out_dir / "certificate.json").exists():
            from station.tui.screens.confirm import ConfirmScreen

            question = ConfirmScreen(
                "Replace the certificate?",
                f"{escape(self.out_dir.name)}/ already holds a certificate.pdf and "
                f"certificate.json; writing again replaces both (the old ones are gone).")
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
        self.query_one("#cert-bar", ProgressBar).display = True
        self.next_step("writing: checking that the calibration reproduces from the session, "
                       "then rendering the PDF ...")
        self.write(state.session_path, state.calibration, state.identify_settings, self.out_dir,
                   overwrite)

    @work(thread=True, exclusive=True, group="certificate", exit_on_error=False)
    def write(self, session_path: Path, cal: Any, settings: Any, out_dir: Path,
              overwrite: bool = False) -> None:
        from station.run.certify import certify, registry_location, validation_session_for
        from station.tui.screens.validate import validation_paths

        started = time.monotonic()
        state = self.app.state
        when = dt.datetime(2026, 1, 1, tzinfo=dt.UTC) if state.options.frozen_clock else None
        try:
            registry = None if state.config is None else registry_location(None, state.config)
            # the validation screen's run of this calibration, when there was one
            validation = validation_session_for(state.calibration_path,
                                                *validation_paths(session_path))
            issued = certify(session_path, cal, settings, out_dir, issued=when,
                             registry=registry, validation_session=validation,
                             overwrite=overwrite)
        except (StationError, Exception) as exc:
            self.app.call_from_thread(self._failed, str(exc))
            return
        self.app.state.certificate = issued
        self.app.call_from_thread(self._done, issued, time.monotonic() - started)

    def _failed(self, message: str) -> None:
        self.writing = False
        self.query_one("#cert-bar", ProgressBar).display = False
        self.query_one("#cert-result", Static).update(
            f"[red]the certificate was not written[/red]: {escape(message)}")
        self.notify(f"certificate not written: {message}", severity="error", timeout=12)
        self.next_step("fix the problem above and press w again")

    def _done(self, issued: Any, elapsed_s: float) -> None:
        self.writing = False
        self.query_one("#cert-bar", ProgressBar).display = False
        self.show(issued)
        self.notify(f"{issued.pdf_path.parent.name}/{issued.pdf_path.name}",
                    title="Certificate written", timeout=4)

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
            f"[b]Written to[/b]   {escape(str(issued.pdf_path.parent))}/",
            f"             {escape(issued.pdf_path.name)}  (the certificate to print or send)",
            f"             {escape(issued.json_path.name)}  (the same, machine-readable)",
        ]
        self.query_one("#cert-result", Static).update("\n".join(lines))
        self.next_step("print or send the PDF. station verify checks the JSON against the "
                       "session. Ctrl+Q quits")

    def action_back(self) -> None:
        self.app.pop_screen()
