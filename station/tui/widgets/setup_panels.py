"""The setup screen's panels: the devices with their live state, the mode, and the form of
the run's configuration and identity (no device I/O here: the screen's workers do it).

  DeviceList  one line (and its readout, error and hint) per device
  ModeLine    attended or unattended, in the operator's words
  SetupForm   the cell file's settings for this run and who and what is calibrated;
              `config(base)` reads the corrections back, refusing a bad field by name
"""

from __future__ import annotations

import dataclasses
from typing import Any

from rich.console import Group
from rich.markup import escape
from textual.app import ComposeResult
from textual.containers import Grid, Vertical
from textual.reactive import reactive
from textual.widgets import Input, Label, Static

from station.errors import StationError
from station.tui.widgets.hanging import hanging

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
NUMBER_FIELDS = ("egm_port", "plan_poses")
DEVICE_LABELS = {"indicator": "Indicator", "rws": "Controller", "egm": "EGM"}
DEVICE_FIELD = {"indicator": "ind_port", "rws": "rws_url", "egm": "egm_port"}


def identity_defaults(config: Any) -> dict[str, str]:
    """The identity fields' initial values: the cell's [identity] section (editable)."""
    ident = config.identity
    return {"robot_serial": ident.robot_serial, "sensor_model": ident.sensor_model,
            "sensor_serial": ident.sensor_serial, "indicator_serial": ident.indicator_serial}


def config_values(config: Any) -> dict[str, str]:
    """The configuration fields' values as the form shows them."""
    return {
        "ind_port": config.indicator.port,
        "ind_map": config.indicator.register_map,
        "rws_url": config.rws.url,
        "rws_rw": "" if config.rws.rw is None else str(config.rws.rw),
        "egm_port": str(config.egm.port),
        "joints": config.joint_source,
    }


def corrected_config(base: Any, value: Any) -> Any:
    """`base` (a CellConfig) with the form's corrections; value(field_id) -> its text.
    StationError naming a bad field."""
    rw_text = value("rws_rw")
    if rw_text not in ("", "6", "7"):
        raise StationError(f"RobotWare must be 6 or 7 (or empty to infer), got {rw_text!r}")
    joints = value("joints") or base.joint_source
    if joints not in ("egm", "rws"):
        raise StationError(f"Joints from must be egm or rws, got {joints!r}")
    try:
        egm_port = int(value("egm_port") or 0)
    except ValueError:
        raise StationError("EGM UDP port must be a number 0..65535") from None
    if not 0 <= egm_port <= 65535:
        raise StationError(f"EGM UDP port {egm_port} must be 0..65535")
    indicator = dataclasses.replace(
        base.indicator, port=value("ind_port") or base.indicator.port,
        register_map=value("ind_map") or base.indicator.register_map)
    return dataclasses.replace(
        base,
        indicator=indicator,
        rws=dataclasses.replace(base.rws, url=value("rws_url") or base.rws.url,
                                rw=int(rw_text) if rw_text else None),
        egm=dataclasses.replace(base.egm, port=egm_port),
        joint_source=joints,
    )


class DeviceLine(Static):
    """One device: a mark, what and where, the live readout; on failure the driver's
    line and what to check."""

    status: reactive[Any] = reactive(None, layout=True)  # station.tui.devices.DeviceStatus
    testing = reactive(False)

    def __init__(self, name: str, **kwargs) -> None:
        super().__init__("", classes="device", **kwargs)
        self.device = name

    def render(self) -> Any:
        label = f"{DEVICE_LABELS[self.device]:<10}"
        status = self.status
        if status is None:
            return f"[dim]○ {label} {'testing ...' if self.testing else 'not connected'}[/dim]"
        warn = status.ok and not status.can_move
        mark = "[yellow]▲[/yellow]" if warn else "[green]●[/green]" if status.ok else "[red]✖[/red]"
        # each part wraps under itself (a hanging indent), not under the mark
        parts = [hanging(f"{mark} [b]{label}[/b] {escape(status.summary)}", 13)]
        if status.readout:
            parts.append(hanging(escape(status.readout), 13, first=13))
        if not status.ok or warn:
            if status.error:
                parts.append(hanging(f"[red]{escape(status.error)}[/red]", 2, first=2))
            if status.hint:
                parts.append(hanging(f"[yellow]→[/yellow] {escape(status.hint)}", 4, first=2))
        return Group(*parts)

    def watch_status(self, status: Any) -> None:
        ok = status is not None and status.ok and status.can_move
        self.set_class(ok, "ok")
        self.set_class(status is not None and not status.ok, "failed")


class DeviceList(Vertical):
    """The cell's devices, one `DeviceLine` each."""

    def compose(self) -> ComposeResult:
        for name in DEVICE_LABELS:
            yield DeviceLine(name, id=f"dev-{name}")

    def show(self, name: str, status: Any, *, testing: bool = False) -> None:
        line = self.query_one(f"#dev-{name}", DeviceLine)
        line.testing = testing
        line.status = status

    def testing(self) -> None:
        for name in DEVICE_LABELS:
            self.show(name, None, testing=True)


class ModeLine(Static):
    attended = reactive(False)

    def render(self) -> str:
        if self.attended:
            return "Mode (F4) [b]attended[/b]: you review every pose: accept, retake or skip"
        return ("Mode (F4) [b]unattended[/b]: the station moves the robot; you watch, pause, "
                "abort")


class SetupForm(Grid):
    """The run's configuration and identity fields (see the module docstring)."""

    def compose(self) -> ComposeResult:
        fields = {f[0]: f for f in CONFIG_FIELDS + IDENTITY_FIELDS}
        for row in FORM_ROWS:
            for field_id in row:
                _, label, placeholder = fields[field_id]
                yield Label(label, classes="form-label")
                yield Input(placeholder=placeholder, id=field_id, compact=True,
                            type="integer" if field_id in NUMBER_FIELDS else "text",
                            classes="wide" if len(row) == 1 else "")

    def value(self, field_id: str) -> str:
        return self.query_one(f"#{field_id}", Input).value.strip()

    def fill(self, values: dict[str, str]) -> None:
        for key, value in values.items():
            self.query_one(f"#{key}", Input).value = value

    def config(self, base: Any) -> Any:
        """`base` with this form's corrections (`corrected_config`)."""
        return corrected_config(base, self.value)

    def field(self, field_id: str) -> Input:
        return self.query_one(f"#{field_id}", Input)
