"""Setup: the cell configuration, who and what is calibrated, and every device tested.

The operator sees the configuration the cell file gave (ports, register map, RWS URL and
RobotWare version, EGM port, joint source) and may correct it here for this run; enters
the operator's name and the serial numbers (pre-filled from the cell's [identity] section,
editable); and gets each device connected and tested with a live readout
(`station.tui.widgets.setup_panels`). Collection can start only when every device
answers; a device that does not shows the driver's message and what to check.

Starting a new session first checks that the sessions folder can be written, then makes
the plan (`station.run.plan.cell_plan`) with its stages shown as they pass. Resuming
reads the session (`check_resume`, read-only) and asks before anything moves. The keys
are function keys because the form's fields take letters. Every device and disk access
runs on a thread: the devices' in `station.tui.bench_worker`, the session's in
`station.tui.session_opener`; this screen holds the layout, the form and the advice, and
shows what their messages say.
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING

from rich.markup import escape
from textual import on
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import Screen
from textual.widgets import Footer, Header, Input, Static

from station.errors import StationError
from station.tui.bench_worker import BenchWorker
from station.tui.screen_worker import ScreenWorker
from station.tui.screens.preparing import PreparingScreen
from station.tui.screens.resume_confirm import ResumeConfirmScreen
from station.tui.session_opener import IDENTITY_ENTRIES, NewSession, SessionOpener
from station.tui.widgets.next_step import NextStep
from station.tui.widgets.notice_line import NoticeLine
from station.tui.widgets.setup_panels import (
    DEVICE_FIELD,
    DEVICE_LABELS,
    DeviceList,
    ModeLine,
    SetupForm,
    config_values,
    identity_defaults,
)

if TYPE_CHECKING:
    from station.config.cell import CellConfig
    from station.tui.devices import DeviceStatus

MIN_PLAN_POSES, MAX_PLAN_POSES = 32, 1000  # more poses than the 31 parameters


class SetupScreen(Screen):
    """Configuration, identity and device checks (see the module docstring)."""

    TITLE = "Setup"
    BINDINGS = [
        Binding("f2", "connect", "Test"),
        Binding("f3", "sessions", "Sessions"),
        Binding("f4", "mode", "Mode"),
        Binding("f5", "start", "Start new"),
        Binding("f6", "history", "History"),
        Binding("pagedown", "scroll(1)", "Scroll", key_display="PgDn", priority=True),
        Binding("pageup", "scroll(-1)", "Scroll up", show=False, priority=True),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.busy = False
        self.attended = False
        self.preparing: PreparingScreen | None = None  # the dialog while a plan is made
        self.bench_worker = BenchWorker(self)
        self.opener = SessionOpener(self)

    # -- layout ------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield Header(icon="")
        with VerticalScroll(id="setup-body"):
            yield Static("", id="cell-title", classes="section-title")
            yield DeviceList(id="devices")
            yield ModeLine(id="mode-line")
            yield Static("Configuration for this run (Tab moves between the fields)",
                         classes="section-title")
            yield SetupForm(classes="form")
        yield NextStep(id="next-step")
        yield NoticeLine(id="notice")
        yield Footer()

    @property
    def form(self) -> SetupForm:
        return self.query_one(SetupForm)

    @property
    def devices(self) -> DeviceList:
        return self.query_one(DeviceList)

    def on_mount(self) -> None:
        state = self.app.state
        self.attended = state.options.attended
        if state.options.frozen_clock:  # snapshots: the cursor must not blink
            for field in self.query(Input):
                field.cursor_blink = False
        self.form.fill(config_values(state.config))
        self.form.fill(dict(identity_defaults(state.config),
                            operator=state.operator or state.config.identity.operator,
                            plan_poses=str(state.options.plan_poses or 120)))
        self.show_mode()
        self.sub_title = state.config.name
        self.query_one("#cell-title", Static).update(
            f"Cell [b]{escape(state.config.name)}[/b], robot {escape(state.config.robot)}"
            + (f", file {escape(Path(state.config.path).name)}" if state.config.path else "")
            + ("  [reverse] virtual cell [/reverse]" if state.options.sim else ""))
        if state.options.sim:
            self.next_step("starting the virtual cell ...")
            self.bench_worker.start_sim()
        else:
            self.check_devices()
        self.set_interval(0.5, self.poll_live)

    def value(self, field_id: str) -> str:
        return self.form.value(field_id)

    def config_from_form(self) -> CellConfig:
        """The configuration with the form's corrections; StationError naming a bad field."""
        return self.form.config(self.app.state.config)

    # -- showing -----------------------------------------------------------------------------
    def show_mode(self) -> None:
        self.query_one(ModeLine).attended = self.attended

    def show_device(self, name: str, status: DeviceStatus, *, testing: bool = False) -> None:
        self.devices.show(name, status, testing=testing)

    def next_step(self, text: str) -> None:
        self.query_one(NextStep).text = text

    def advise(self) -> None:
        bench = self.app.bench
        if bench is None or not bench.status:
            self.next_step("press F2 to connect and test the devices")
            return
        failed = [DEVICE_LABELS[n] for n, s in bench.status.items() if not s.ok]
        if failed:
            self.next_step(f"fix the {', '.join(failed).lower()} as said above, then press F2 "
                           "to test again")
        elif not bench.ready(self.attended):
            self.next_step("the station cannot move the robot (see Controller): fix that and "
                           "press F2, or press F4 for attended mode and move it yourself")
        elif not self.value("operator"):
            self.next_step("every device answers. Type the operator's name, then press F5 to "
                           "start a new session (F3: resume or identify one)")
        else:
            self.next_step("every device answers. Press F5 to start a new session of "
                           f"{self.value('plan_poses') or 120} poses (F3: resume or identify "
                           "one, F6: the robot's history and a drift check)")

    @on(Input.Changed, "#operator")
    def operator_changed(self, event: Input.Changed) -> None:
        self.app.state.operator = event.value.strip()
        if not self.busy:
            self.advise()

    # -- the virtual cell and the devices ----------------------------------------------------
    def on_bench_worker_sim_started(self, message: BenchWorker.SimStarted) -> None:
        self.app.state.config = message.config
        self.form.fill(config_values(message.config))
        self.check_devices()

    def action_connect(self) -> None:
        """F2: test the devices again, saying so at once (the operator pressed a key)."""
        self.check_devices(announce=True)

    def check_devices(self, *, announce: bool = False) -> None:
        if self.app.collecting:
            self.notify("a collection is running: the devices are in use", severity="warning")
            return
        if self.busy:
            self.notify("already testing the devices: wait for the result", timeout=3)
            return
        try:
            config = self.config_from_form()
        except StationError as exc:
            self.notify(str(exc), severity="error", timeout=8)
            return
        self.app.state.config = config
        self.busy = True
        self.next_step("connecting and testing the devices ...")
        if announce:
            self.notify("connecting and testing the indicator, the controller and EGM ...",
                        title="Device test", timeout=3)
        self.devices.testing()
        self.bench_worker.connect(config, attended=lambda: self.attended)

    def on_bench_worker_device_shown(self, message: BenchWorker.DeviceShown) -> None:
        self.show_device(message.status.name, message.status)

    def on_bench_worker_tested(self, message: BenchWorker.Tested) -> None:
        self.busy = False
        bench = self.app.bench
        if bench is not None:
            failed = [DEVICE_LABELS[s.name].lower() for s in bench.status.values() if not s.ok]
            if failed:
                self.notify(f"not answering: {', '.join(failed)}. What to check is under "
                            "Devices.", title="Device test", severity="error", timeout=6)
                name = next(n for n, s in bench.status.items() if not s.ok)
                field = self.form.field(DEVICE_FIELD[name])
                field.focus(scroll_visible=False)  # the form into view, without animation
                self.query_one("#setup-body", VerticalScroll).scroll_to_widget(field,
                                                                                animate=False)
            else:
                self.notify("every device answers", title="Device test", timeout=3)
        self.advise()

    def poll_live(self) -> None:
        if self.busy or self.app.collecting or self.app.bench is None or not self.is_current:
            return
        self.bench_worker.read_live()

    def on_bench_worker_live_read(self, message: BenchWorker.LiveRead) -> None:
        for name, status in message.statuses.items():
            self.show_device(name, status)
            was = message.before.get(name)
            if was is True and not status.ok:
                self.notify(f"{DEVICE_LABELS[name]} stopped answering: {status.error}",
                            severity="error", timeout=8)
            elif was is False and status.ok:
                self.notify(f"{DEVICE_LABELS[name]} answers again", timeout=4)
        if not self.busy:
            self.advise()

    def on_screen_worker_notice(self, message: ScreenWorker.Notice) -> None:
        self.app.notify(message.text, severity=message.severity, timeout=message.timeout)

    def on_screen_worker_fatal(self, message: ScreenWorker.Fatal) -> None:
        self.app.stop_fatally(message.error)

    # -- keys --------------------------------------------------------------------------------
    def action_scroll(self, pages: int) -> None:
        body = self.query_one("#setup-body", VerticalScroll)
        if pages > 0:
            body.scroll_page_down()
        else:
            body.scroll_page_up()

    def action_mode(self) -> None:
        self.attended = not self.attended
        self.show_mode()
        if not self.busy:
            self.advise()
        bench = self.app.bench
        if bench is not None and bench.rapid_mover is not None:
            bench.devices.mover = None if self.attended else bench.rapid_mover

    def action_sessions(self) -> None:
        self.app.open_resume()

    def action_history(self) -> None:
        self.app.open_history()

    def action_start(self) -> None:
        self.start_collection(resume_path=None)

    # -- a new session, or a resumed one -----------------------------------------------------
    def ready_to_collect(self) -> str | None:
        """The operator's name, or None after saying what is missing."""
        app = self.app
        if app.collecting:
            self.notify("a collection is already running", severity="warning")
            return None
        bench = app.bench
        if self.busy or bench is None or not bench.ready(self.attended):
            self.notify("not ready: see Devices for what to fix, then press F2 to test again",
                        severity="error", timeout=6)
            return None
        operator = self.value("operator")
        if not operator:
            self.notify("type the operator's name first", severity="error")
            self.form.field("operator").focus()
            return None
        return operator

    def start_collection(self, resume_path: Path | None) -> None:
        """Start a new session (resume_path None) or offer to continue the one at
        resume_path (read first, then asked, then opened)."""
        operator = self.ready_to_collect()
        if operator is None:
            return
        self.busy = True
        if resume_path is not None:
            self.next_step(f"reading {Path(resume_path).name} ...")
            self.opener.check(Path(resume_path), self.app.state.config, self.app.sim_request())
            return
        try:
            n = int(self.value("plan_poses") or 120)
        except ValueError:
            n = 0
        if not MIN_PLAN_POSES <= n <= MAX_PLAN_POSES:
            self.busy = False
            self.notify(f"Plan poses must be a number from {MIN_PLAN_POSES} to "
                        f"{MAX_PLAN_POSES} (more poses than the 31 parameters)",
                        severity="error")
            return
        self.preparing = PreparingScreen(f"Preparing a session of {n} poses",
                                         clock=not self.app.state.options.frozen_clock)
        self.app.push_screen(self.preparing, lambda _: self.not_opened())
        self.next_step("making the plan (see the dialog) ...")
        self.opener.new(self.new_session(n, operator), self.preparing, self.app.bench.devices)

    def new_session(self, n_poses: int, operator: str) -> NewSession:
        """What the new session is made of: the cell, the run and the form's identity."""
        state, bench = self.app.state, self.app.bench
        return NewSession(
            config=state.config, n_poses=n_poses, operator=operator,
            entries={name: self.value(name) for name in IDENTITY_ENTRIES},
            robotware=getattr(bench.rws, "rw", state.config.rws.rw),
            sim=self.app.sim_request(), attended=self.attended, seed=state.options.seed,
            sessions_dir=state.options.sessions_dir, state_dir=state.options.state_dir)

    def on_session_opener_resumable(self, message: SessionOpener.Resumable) -> None:
        check = message.check

        def answered(yes: bool | None) -> None:
            if yes:
                self.next_step(f"resuming {check.path.name} ...")
                self.opener.resume(check, self.app.bench.devices, attended=self.attended,
                                   state=self.app.state.options.state_dir)
            else:
                self.notify(f"{check.path.name} was left as it was", timeout=4)
                self.not_opened()

        self.app.push_screen(ResumeConfirmScreen(check, self.attended), answered)

    def on_session_opener_opened(self, message: SessionOpener.Opened) -> None:
        app, run = self.app, message.run
        run.subscribe(app.collect_events.post)
        app.state.session_path = run.path
        app.run_ = run
        self.busy = False
        self.preparing = None
        if message.dialog is not None:
            message.dialog.done()  # its callback is not_opened's advice: harmless now
        self.advise()
        app.open_collection()

    def on_session_opener_not_opened(self, message: SessionOpener.NotOpened) -> None:
        self.not_opened()

    def not_opened(self) -> None:
        self.busy = False
        self.preparing = None
        self.advise()
