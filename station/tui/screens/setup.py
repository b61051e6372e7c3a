"""Setup: the cell configuration, who and what is calibrated, and every device tested.

The operator sees the configuration the cell file gave (ports, register map, RWS URL and
RobotWare version, EGM port, joint source) and may correct it here for this run; enters
the operator's name and the serial numbers (pre-filled from the cell's [identity] section,
editable); and gets each device connected and tested
with a live readout. Collection can start only when every device answers; a device that
does not shows the driver's message and what to check. The keys are function keys
because the form's fields take letters.
"""

from __future__ import annotations

import dataclasses
import datetime as dt
from typing import Any

from rich.markup import escape
from textual import work
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import Grid, Vertical, VerticalScroll
from textual.screen import Screen
from textual.widgets import Footer, Header, Input, Label, Static

from drivers.errors import FakeFailed
from station.errors import StationError

# (input id, label, placeholder)
CONFIG_FIELDS = (
    ("ind_port", "Indicator port", "/dev/ttyUSB0"),
    ("ind_map", "Register map", "generic-float32 or a TOML path"),
    ("rws_url", "RWS URL", "http://192.168.125.1"),
    ("rws_rw", "RobotWare", "6 or 7"),
    ("egm_port", "EGM UDP port", "0 = not used"),
    ("joints", "Joints from", "egm or rws"),
)
IDENTITY_FIELDS = (
    ("operator", "Operator", "your name"),
    ("robot_serial", "Robot serial", "e.g. 120-503412"),
    ("sensor_model", "Sensor model", "drawstring sensor type"),
    ("sensor_serial", "Sensor serial", ""),
    ("indicator_serial", "Indic. serial", ""),
    ("plan_poses", "Plan poses", "120"),
)
# The form's rows: two short fields side by side, or one long field across the row, so
# that no value is cut at 80 columns (a register map path, a sensor model).
FORM_ROWS = (
    ("ind_port", "rws_rw"),
    ("ind_map",),
    ("rws_url",),
    ("egm_port", "joints"),
    ("operator", "plan_poses"),
    ("sensor_model",),
    ("robot_serial", "sensor_serial"),
    ("indicator_serial",),
)
DEVICE_LABELS = {"indicator": "Indicator", "rws": "Controller", "egm": "EGM"}


def identity_defaults(config: Any) -> dict[str, str]:
    """The identity fields' initial values: the cell's [identity] section (editable)."""
    ident = config.identity
    return {"robot_serial": ident.robot_serial, "sensor_model": ident.sensor_model,
            "sensor_serial": ident.sensor_serial, "indicator_serial": ident.indicator_serial}


class SetupScreen(Screen):
    """Configuration, identity and device checks (see the module docstring)."""

    TITLE = "Setup"
    BINDINGS = [
        Binding("f2", "connect", "Connect/test"),
        Binding("f3", "sessions", "Sessions"),
        Binding("f4", "mode", "Mode"),
        Binding("f5", "start", "Start new"),
        Binding("pagedown", "scroll(1)", "Scroll", key_display="PgDn/PgUp", priority=True),
        Binding("pageup", "scroll(-1)", "Scroll up", show=False, priority=True),
    ]

    def __init__(self) -> None:
        super().__init__()
        self.busy = False
        self.attended = False
        self._statuses: dict[str, Any] = {}

    # -- layout ------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield Header(icon="")
        with VerticalScroll(id="setup-body"):
            yield Static("", id="cell-title", classes="section-title")
            with Vertical(id="devices"):
                for name in DEVICE_LABELS:
                    yield Static("", id=f"dev-{name}", classes="device")
            yield Static("", id="mode-line")
            yield Static("Configuration for this run (Tab moves between the fields)",
                         classes="section-title")
            fields = {f[0]: f for f in CONFIG_FIELDS + IDENTITY_FIELDS}
            with Grid(classes="form"):
                for row in FORM_ROWS:
                    for field_id in row:
                        _, label, placeholder = fields[field_id]
                        yield Label(label, classes="form-label")
                        kind = "integer" if field_id in ("egm_port", "plan_poses") else "text"
                        yield Input(placeholder=placeholder, id=field_id, compact=True, type=kind,
                                    classes="wide" if len(row) == 1 else "")
        yield Static("", id="next-step", classes="next-step")
        yield Footer()

    def on_mount(self) -> None:
        app = self.app
        state = app.state
        self.attended = state.options.attended
        if state.options.frozen_clock:  # snapshots: the cursor must not blink
            for field in self.query(Input):
                field.cursor_blink = False
        self.fill_form(state.config)
        ident = dict(identity_defaults(state.config), operator=state.operator
                     or state.config.identity.operator,
                     plan_poses=str(state.options.plan_poses or 120))
        for key, value in ident.items():
            self.query_one(f"#{key}", Input).value = value
        self.show_mode()
        self.sub_title = state.config.name
        from pathlib import Path

        self.query_one("#cell-title", Static).update(
            f"Cell [b]{escape(state.config.name)}[/b], robot {escape(state.config.robot)}"
            + (f", file {escape(Path(state.config.path).name)}" if state.config.path else "")
            + ("  [reverse] virtual cell [/reverse]" if state.options.sim else ""))
        for name in DEVICE_LABELS:
            self.show_device(name, None)
        if state.options.sim:
            self.next_step("Starting the virtual cell ...")
            self.start_sim()
        else:
            self.check_devices()
        self.set_interval(0.5, self.poll_live)

    def fill_form(self, config: Any) -> None:
        values = {
            "ind_port": config.indicator.port,
            "ind_map": config.indicator.register_map,
            "rws_url": config.rws.url,
            "rws_rw": "" if config.rws.rw is None else str(config.rws.rw),
            "egm_port": str(config.egm.port),
            "joints": config.joint_source,
        }
        for key, value in values.items():
            self.query_one(f"#{key}", Input).value = value

    def value(self, field_id: str) -> str:
        return self.query_one(f"#{field_id}", Input).value.strip()

    def config_from_form(self) -> Any:
        """The configuration with the form's corrections; StationError naming a bad field."""
        c = self.app.state.config
        rw_text = self.value("rws_rw")
        if rw_text not in ("", "6", "7"):
            raise StationError(f"RobotWare must be 6 or 7 (or empty to infer), got {rw_text!r}")
        joints = self.value("joints") or c.joint_source
        if joints not in ("egm", "rws"):
            raise StationError(f"Joints from must be egm or rws, got {joints!r}")
        try:
            egm_port = int(self.value("egm_port") or 0)
        except ValueError:
            raise StationError("EGM UDP port must be a number 0..65535") from None
        if not 0 <= egm_port <= 65535:
            raise StationError(f"EGM UDP port {egm_port} must be 0..65535")
        indicator = dataclasses.replace(
            c.indicator, port=self.value("ind_port") or c.indicator.port,
            register_map=self.value("ind_map") or c.indicator.register_map)
        return dataclasses.replace(
            c,
            indicator=indicator,
            rws=dataclasses.replace(c.rws, url=self.value("rws_url") or c.rws.url,
                                    rw=int(rw_text) if rw_text else None),
            egm=dataclasses.replace(c.egm, port=egm_port),
            joint_source=joints,
        )

    # -- showing -----------------------------------------------------------------------------
    def show_mode(self) -> None:
        if self.attended:
            text = ("Mode (F4) [b]attended[/b]: you review every pose: accept, retake or skip")
        else:
            text = ("Mode (F4) [b]unattended[/b]: the station moves the robot; you watch, "
                    "pause or abort")
        self.query_one("#mode-line", Static).update(text)

    def show_device(self, name: str, status: Any, *, testing: bool = False) -> None:
        label = f"{DEVICE_LABELS[name]:<10}"
        widget = self.query_one(f"#dev-{name}", Static)
        if status is None:
            widget.update(f"[dim]○ {label} {'testing ...' if testing else 'not connected'}[/dim]")
            widget.set_class(False, "ok")
            widget.set_class(False, "failed")
            return
        self._statuses[name] = status
        warn = status.ok and not status.can_move
        mark = "[yellow]▲[/yellow]" if warn else "[green]●[/green]" if status.ok else "[red]✖[/red]"
        lines = [f"{mark} [b]{label}[/b] {escape(status.summary)}"]
        if status.readout:
            lines.append(f"  {'':10} {escape(status.readout)}")
        if not status.ok or warn:
            if status.error:
                lines.append(f"  [red]{escape(status.error)}[/red]")
            if status.hint:
                lines.append(f"  [yellow]→[/yellow] {escape(status.hint)}")
        widget.update("\n".join(lines))
        widget.set_class(status.ok and not warn, "ok")
        widget.set_class(not status.ok, "failed")

    def next_step(self, text: str) -> None:
        self.query_one("#next-step", Static).update(f"[b]Next:[/b] {text}")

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
                           f"{self.value('plan_poses') or 120} poses (F3: resume or identify one)")

    def on_input_changed(self, event: Input.Changed) -> None:
        if event.input.id == "operator":
            self.app.state.operator = event.value.strip()
            if not self.busy:
                self.advise()

    # -- workers -----------------------------------------------------------------------------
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
        self.fill_form(config)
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
        for name in DEVICE_LABELS:
            self.show_device(name, None, testing=True)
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
                first = {"indicator": "ind_port", "rws": "rws_url", "egm": "egm_port"}
                name = next(n for n, s in bench.status.items() if not s.ok)
                field = self.query_one(f"#{first[name]}", Input)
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

    # -- actions -----------------------------------------------------------------------------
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

    def action_start(self) -> None:
        self.start_collection(resume_path=None)

    def start_collection(self, resume_path: Any) -> None:
        """Start a new session (resume_path None) or continue the one at resume_path."""
        app = self.app
        if app.collecting:
            self.notify("a collection is already running", severity="warning")
            return
        bench = app.bench
        if self.busy or bench is None or not bench.ready(self.attended):
            self.notify("not ready: see Devices for what to fix, then press F2 to test again",
                        severity="error", timeout=6)
            return
        operator = self.value("operator")
        if not operator:
            self.notify("type the operator's name first", severity="error")
            self.query_one("#operator", Input).focus()
            return
        try:
            n = int(self.value("plan_poses") or 120)
        except ValueError:
            n = 0
        if resume_path is None and not 31 < n <= 1000:
            self.notify("Plan poses must be a number from 32 to 1000 (more poses than the 31 "
                        "parameters)", severity="error")
            return
        self.busy = True
        self.next_step("making the plan and opening the session ..." if resume_path is None
                       else f"resuming {resume_path} ...")
        self.open_session(n, operator, resume_path)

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
    def open_session(self, n: int, operator: str, resume_path: Any) -> None:
        from station.run.collection import CollectionRun, check_resume
        from station.run.plan import PlanRequest, cell_plan
        from station.tui.sessions import new_session_path, remember, state_dir

        app = self.app
        state = app.state
        config = state.config
        try:
            if resume_path is None:
                plan = cell_plan(config, PlanRequest(n_poses=n, seed=state.options.seed,
                                                     compare_random=False)).joints_deg
                stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
                path = new_session_path(state.options.sessions_dir, config.name,
                                        self.value("robot_serial"), stamp)
                run = CollectionRun.new(path, self.session_config(), self.identity(operator),
                                        plan, app.bench.devices)
            else:
                check = check_resume(resume_path, cell=config, sim=self.sim_request())
                run = CollectionRun.resume(check, app.bench.devices, attended=self.attended)
            run.subscribe(app.collect_events.post)
            remember(state_dir(state.options.state_dir), run.path)
        except (StationError, Exception) as exc:
            app.call_from_thread(app.notify, f"cannot start: {exc}", severity="error", timeout=10)
            app.call_from_thread(self._open_failed)
            return
        state.session_path = run.path
        app.run_ = run
        app.call_from_thread(self._opened)

    def _open_failed(self) -> None:
        self.busy = False
        self.advise()

    def _opened(self) -> None:
        self.busy = False
        self.advise()
        self.app.open_collection()
