"""The operator TUI of the calibration station (`station tui`).

Screens, in the order an operator meets them (each in `station/tui/screens/`):
setup (configuration, identity, devices tested with a live readout) -> collection (the
`station.collect.procedure` procedure, pose by pose) -> identification, then the job's
steps (`station.tui.job`): validation on fresh poses, certificate, compensation; the
sessions (resume one, identify one) and the robot's history with its drift check from
setup. The app holds the shared `StationState`, starts the virtual cell with --sim,
routes notifications to the screen's notice line, and closes devices, session and cell
on the way out. Everything that talks to a device or the disk runs in
`@work(thread=True)` workers.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable
from pathlib import Path
from typing import Any

from textual.app import App
from textual.binding import Binding
from textual.css.query import NoMatches
from textual.message import Message
from textual.screen import Screen

from station import run as steps
from station.tui import job, screens
from station.tui.screens.confirm import ConfirmScreen
from station.tui.screens.step_screen import StepScreen
from station.tui.state import StationState, TuiOptions
from station.tui.widgets.notice_line import NoticeLine

log = logging.getLogger("station.tui")


class CollectMessage(Message):
    """One `station.collect.events.CollectEvent` carried from the procedure's thread to the UI."""

    def __init__(self, event: Any) -> None:
        super().__init__()
        self.event = event


class CollectBus:
    """The run's subscriber: each event becomes a message on the UI thread."""

    def __init__(self, app: App) -> None:
        self.app = app

    def post(self, event: Any) -> None:
        self.app.post_message(CollectMessage(event))


class StationApp(App):
    """The calibration station's operator interface."""

    CSS_PATH = "station.tcss"
    TITLE = "Calibration station"
    ENABLE_COMMAND_PALETTE = False
    BINDINGS = [Binding("ctrl+q", "quit", "Quit", priority=True)]

    def __init__(self, config: Any, options: TuiOptions | None = None, *,
                 first_screen: Callable[[], Screen] | None = None) -> None:
        """config: a `station.config.cell.CellConfig`. first_screen: a factory of the screen to
        open instead of setup (tests and snapshots enter a screen directly)."""
        super().__init__()
        self.state = StationState(options or TuiOptions(), config=config)
        self.first_screen = first_screen
        self.notified: list[tuple[str, str, str]] = []  # (severity, title, message), all of them
        self.fatal_error: Exception | None = None  # set by stop_fatally
        self.run_: Any = None  # station.run.collection.CollectionRun while a session is open
        self.bench: Any = None  # station.tui.devices.DeviceBench
        self._egm_listener: Any = None
        self.collect_events = CollectBus(self)
        self.collect_screen: Any = None  # the CollectScreen showing the run, if any

    def notify(self, message: str, *, title: str = "", severity: Any = "information",
               timeout: float | None = None, markup: bool = False) -> None:
        """A notice in the screen's notice line (a toast on dialogs), also kept in
        `notified` and the log (device messages are not markup)."""
        self.notified.append((str(severity), title, message))
        log.log(logging.ERROR if severity == "error" else logging.INFO, "%s %s", title, message)
        lines = self.screen.query(NoticeLine) if self.screen_stack else ()
        if lines:
            lines.first().show(message, title, str(severity), timeout)
            return
        super().notify(message, title=title, severity=severity, timeout=timeout, markup=markup)

    # -- the job's steps ---------------------------------------------------------------------
    @property
    def robot_ready(self) -> bool:
        """The devices answer and the station can move the robot (unattended)."""
        bench = self.bench
        return bench is not None and bench.ready(attended=False) and not self.collecting

    def job_steps(self) -> list[job.Step]:
        return job.job_steps(self.state, robot_ready=self.robot_ready)

    def open_step(self, name: str) -> None:
        """Open the screen of the job's step `name` on top of identification, or say why
        the step is not possible yet."""
        wanted = job.step(self.job_steps(), name)
        if wanted.blocked:
            self.notify(wanted.blocked, severity="warning")
            return
        if isinstance(self.screen, StepScreen) and self.screen.STEP != "identify":
            self.pop_screen()  # back to identification: one step screen at a time
        if name == "identify":
            return
        self.push_screen({"validate": self.validation_screen,
                          "certify": self.certificate_screen,
                          "compensate": self.compensation_screen}[name]())

    # -- navigation --------------------------------------------------------------------------
    def on_mount(self) -> None:
        self.push_screen(self.first_screen() if self.first_screen else screens.setup.SetupScreen())

    def open_collection(self) -> None:
        self.push_screen(screens.collect.CollectScreen())

    def open_identification(self, session_path: Path) -> None:
        self.state.session_path = Path(session_path)
        self.push_screen(screens.identify.IdentifyScreen())

    @staticmethod
    def certificate_screen() -> Screen:
        return screens.certificate.CertificateScreen()

    @staticmethod
    def validation_screen() -> Screen:
        return screens.validate.ValidationScreen()

    @staticmethod
    def compensation_screen() -> Screen:
        return screens.compensate.CompensationScreen()

    def open_certificate(self) -> None:
        self.open_step("certify")

    def open_validation(self) -> None:
        self.open_step("validate")

    def open_compensation(self) -> None:
        self.open_step("compensate")

    def open_resume(self) -> None:
        self.push_screen(screens.resume.ResumeScreen())

    def open_history(self) -> None:
        self.push_screen(screens.history.HistoryScreen())

    def on_collect_message(self, message: CollectMessage) -> None:
        screen = self.collect_screen
        if screen is None:
            return
        try:
            screen.handle_event(message.event)
        except NoMatches as exc:
            # the app is closing and the screen's widgets went before the collection's last
            # event ("stopped") arrived: the session file has it, the screen need not
            log.debug("collection event for a closing screen: %s", exc)

    # -- the virtual cell --------------------------------------------------------------------
    def start_sim(self) -> Any:
        """Start the virtual cell (blocking: call from a worker); returns the config that
        points at its fakes."""
        o = self.state.options
        settings = steps.sim_settings(self.state.config, seed=o.seed, faults=o.faults,
                                time_scale=o.time_scale,
                                n_poses=o.sim_poses or o.plan_poses or 120)
        cell, on_cell, listener = steps.start_cell(self.state.config, settings)
        self.state.cell = cell
        self._egm_listener = listener
        return on_cell

    def sim_request(self) -> Any:
        """The virtual cell this app runs, as `station.run` takes it
        (`station.run.collection.SimRequest`; None on a real cell)."""
        cell = self.state.cell
        return None if cell is None else steps.SimRequest(
            seed=self.state.options.seed, faults=str(cell.settings.faults),
            time_scale=self.time_scale)

    @property
    def egm_listener(self) -> Any:
        return self._egm_listener

    @property
    def time_scale(self) -> float:
        """How much faster than life the virtual cell runs (1.0 on a real cell)."""
        cell = self.state.cell
        return cell.settings.motion.time_scale if cell is not None else 1.0

    @property
    def collecting(self) -> bool:
        return self.run_ is not None and self.run_.summary is None and not self.run_.error

    # -- leaving -----------------------------------------------------------------------------
    async def action_quit(self) -> None:
        if self.collecting:
            screen = self.collect_screen
            release = screen.hold_for_question() if screen is not None else (lambda: None)

            def answered(yes: bool | None) -> None:
                if yes:
                    self.run_.stop()
                    self.exit()
                else:
                    release()

            self.push_screen(ConfirmScreen(
                "Stop the collection and quit?",
                "The collection is paused while you decide. The current pose finishes; the "
                "session stays incomplete and can be resumed."), answered)
            return
        measuring = getattr(self.screen, "run_", None)  # a validation or drift check's run
        if measuring is not None and not measuring.finished.is_set():
            measuring.collector.pause()

            def stop(yes: bool | None) -> None:
                if yes:
                    measuring.stop()  # the pose under way ends, then its file closes

                    def when_done() -> None:
                        if measuring.finished.is_set():
                            self.exit()

                    self.set_interval(0.1, when_done)
                else:
                    measuring.collector.resume()

            self.push_screen(ConfirmScreen(
                "Stop the measurement and quit?",
                "It is paused while you decide; a stopped validation or check gives no "
                "figures."), stop)
            return
        self.exit()

    def stop_fatally(self, error: Exception) -> None:
        """Leave at once with exit code 2 and `error` as the one line on stderr (a loopback
        fake that broke inside: the virtual cell cannot go on, and no advice on screen
        could help). The session keeps every pose stored so far."""
        self.fatal_error = error
        self.exit(return_code=2)

    def shutdown(self) -> None:
        """Close the session, the devices and the virtual cell (idempotent)."""
        run, self.run_ = self.run_, None
        if run is not None:
            run.stop()
            with contextlib.suppress(Exception):
                run.close(complete=False)
        bench, self.bench = self.bench, None
        if bench is not None:
            bench.close()
        if self._egm_listener is not None:
            with contextlib.suppress(Exception):
                self._egm_listener.stop()
            self._egm_listener = None
        cell, self.state.cell = self.state.cell, None
        if cell is not None:
            cell.stop()

    def on_unmount(self) -> None:
        self.shutdown()
