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
are function keys because the form's fields take letters; every device and disk access
runs in a worker.
"""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Any

from rich.markup import escape
from textual import on, work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import Screen
from textual.widgets import Footer, Header, Input, Static

from drivers.errors import FakeFailed
from station.errors import StationError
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
        self.preparing: Any = None  # the PreparingScreen while a plan is made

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
            self.start_sim()
        else:
            self.check_devices()
        self.set_interval(0.5, self.poll_live)

    def value(self, field_id: str) -> str:
        return self.form.value(field_id)

    def config_from_form(self) -> Any:
        """The configuration with the form's corrections; StationError naming a bad field."""
        return self.form.config(self.app.state.config)

    # -- showing -----------------------------------------------------------------------------
    def show_mode(self) -> None:
        self.query_one(ModeLine).attended = self.attended

    def show_device(self, name: str, status: Any, *, testing: bool = False) -> None:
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
    @work(thread=True, exclusive=True, group="setup", exit_on_error=False)
    def start_sim(self) -> None:
        try:
            config = self.app.start_sim()
        except (StationError, Exception) as exc:  # a cell that cannot start: say so, stay up
            self.app.call_from_thread(self.app.notify, f"virtual cell did not start: {exc}",
                                      severity="error", timeout=10)
            return
        self.app.call_from_thread(self._sim_started, config)

    def _sim_started(self, config: Any) -> None:
        self.app.state.config = config
        self.form.fill(config_values(config))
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
        self.connect_devices(config)

    @work(thread=True, exclusive=True, group="setup", exit_on_error=False)
    def connect_devices(self, config: Any) -> None:
        from station.tui.devices import DeviceBench

        app = self.app
        try:
            old, app.bench = app.bench, None
            if old is not None:
                old.close()
            bench = DeviceBench(config, egm_listener=app.egm_listener)
            for connect in (bench.connect_indicator, lambda: bench.connect_rws(self.attended),
                            bench.connect_egm):
                status = connect()
                app.call_from_thread(self.show_device, status.name, status)
            app.bench = bench
        except FakeFailed as exc:
            app.call_from_thread(app.stop_fatally, exc)
        except Exception as exc:  # never let a device problem take the screen down
            app.call_from_thread(app.notify, f"device test failed: {exc}", severity="error")
        finally:
            app.call_from_thread(self._connected)

    def _connected(self) -> None:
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
        self.read_live()

    @work(thread=True, exclusive=True, group="live", exit_on_error=False)
    def read_live(self) -> None:
        bench = self.app.bench
        if bench is None:
            return
        before = {n: s.ok for n, s in bench.status.items()}
        try:
            statuses = bench.read_live()
        except FakeFailed as exc:
            self.app.call_from_thread(self.app.stop_fatally, exc)
            return
        except Exception as exc:  # a readout problem is shown, never raised
            self.app.call_from_thread(self.app.notify, f"live readout: {exc}", severity="error")
            return
        self.app.call_from_thread(self._live, statuses, before)

    def _live(self, statuses: dict, before: dict) -> None:
        for name, status in statuses.items():
            self.show_device(name, status)
            if before.get(name) is True and not status.ok:
                self.notify(f"{DEVICE_LABELS[name]} stopped answering: {status.error}",
                            severity="error", timeout=8)
            elif before.get(name) is False and status.ok:
                self.notify(f"{DEVICE_LABELS[name]} answers again", timeout=4)
        if not self.busy:
            self.advise()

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

    def start_collection(self, resume_path: Any) -> None:
        """Start a new session (resume_path None) or offer to continue the one at
        resume_path (read first, then asked, then opened)."""
        operator = self.ready_to_collect()
        if operator is None:
            return
        self.busy = True
        if resume_path is not None:
            self.next_step(f"reading {Path(resume_path).name} ...")
            self.check_resumable(Path(resume_path))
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
        from station.tui.screens.preparing import PreparingScreen

        self.preparing = PreparingScreen(f"Preparing a session of {n} poses",
                                         clock=not self.app.state.options.frozen_clock)
        self.app.push_screen(self.preparing, lambda _: self._open_failed())
        self.next_step("making the plan (see the dialog) ...")
        self.new_session(n, operator)

    def identity(self, operator: str) -> dict[str, Any]:
        """The session identity: the cell's ([identity], devices) with the form's entries."""
        from station.run.devices import cell_identity

        config = self.app.state.config
        bench = self.app.bench
        rw = getattr(bench.rws, "rw", config.rws.rw)
        ident = cell_identity(config, config.register_map(), controller_url=config.rws.url,
                              robotware=rw)
        ident["robot"]["serial"] = self.value("robot_serial")
        ident["sensor"]["serial"] = self.value("sensor_serial")
        ident["sensor"]["model"] = self.value("sensor_model") or ident["sensor"]["model"]
        ident["indicator"]["serial"] = self.value("indicator_serial")
        ident["operator"] = operator
        return ident

    def sim_request(self) -> Any:
        """The virtual cell this app runs (None: a real cell), as `station.run` takes it."""
        return self.app.sim_request()

    def session_config(self) -> Any:
        """What the new session records of its cell and run
        (`station.config.session.SessionConfig`)."""
        from station.run.collection import new_session_config, sim_run

        config = self.app.state.config
        request = self.sim_request()
        return new_session_config(config, None if request is None else sim_run(config, request),
                                  attended=self.attended)

    @work(thread=True, exclusive=True, group="setup", exit_on_error=False)
    def new_session(self, n: int, operator: str) -> None:
        from station.run.collection import CollectionRun
        from station.run.plan import PlanRequest, cell_plan
        from station.tui.sessions import check_writable, new_session_path, remember, state_dir

        app, state, dialog = self.app, self.app.state, self.preparing
        config = state.config
        try:
            app.call_from_thread(dialog.begin, "the sessions folder can be written")
            check_writable(state.options.sessions_dir)
            plan = cell_plan(config, PlanRequest(n_poses=n, seed=state.options.seed,
                                                 compare_random=False),
                             progress=lambda stage, text: app.call_from_thread(
                                 dialog.plan_stage, stage, text)).joints_deg
            stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
            path = new_session_path(state.options.sessions_dir, config.name,
                                    self.value("robot_serial"), stamp)
            app.call_from_thread(dialog.begin, f"opening {path.name}")
            run = CollectionRun.new(path, self.session_config(), self.identity(operator),
                                    plan, app.bench.devices)
            remember(state_dir(state.options.state_dir), run.path)
        except (StationError, Exception) as exc:
            app.call_from_thread(dialog.failed, f"cannot start: {exc}")
            app.call_from_thread(app.notify, f"cannot start: {exc}", severity="error",
                                 timeout=10)
            return
        app.call_from_thread(self._run_opened, run, dialog)

    @work(thread=True, exclusive=True, group="setup", exit_on_error=False)
    def check_resumable(self, path: Path) -> None:
        from station.run.collection import check_resume

        try:
            check = check_resume(path, cell=self.app.state.config, sim=self.sim_request())
        except (StationError, Exception) as exc:
            self.app.call_from_thread(self.app.notify, f"cannot resume: {exc}",
                                      severity="error", timeout=10)
            self.app.call_from_thread(self._open_failed)
            return
        self.app.call_from_thread(self._ask_resume, check)

    def _ask_resume(self, check: Any) -> None:
        from station.tui.screens.resume_confirm import ResumeConfirmScreen

        def answered(yes: bool | None) -> None:
            if yes:
                self.next_step(f"resuming {check.path.name} ...")
                self.resume_session(check)
            else:
                self.notify(f"{check.path.name} was left as it was", timeout=4)
                self._open_failed()

        self.app.push_screen(ResumeConfirmScreen(check, self.attended), answered)

    @work(thread=True, exclusive=True, group="setup", exit_on_error=False)
    def resume_session(self, check: Any) -> None:
        from station.run.collection import CollectionRun
        from station.tui.sessions import remember, state_dir

        app = self.app
        try:
            run = CollectionRun.resume(check, app.bench.devices, attended=self.attended)
            remember(state_dir(app.state.options.state_dir), run.path)
        except (StationError, Exception) as exc:
            app.call_from_thread(app.notify, f"cannot resume: {exc}", severity="error",
                                 timeout=10)
            app.call_from_thread(self._open_failed)
            return
        app.call_from_thread(self._run_opened, run, None)

    def _run_opened(self, run: Any, dialog: Any) -> None:
        app = self.app
        run.subscribe(app.collect_events.post)
        app.state.session_path = run.path
        app.run_ = run
        self.busy = False
        self.preparing = None
        if dialog is not None:
            dialog.done()  # its callback is _open_failed's advice: harmless now
        self.advise()
        app.open_collection()

    def _open_failed(self) -> None:
        self.busy = False
        self.preparing = None
        self.advise()
