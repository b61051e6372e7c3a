"""Opening, testing and watching the cell's devices one by one, for the setup screen.

`station.run.devices.open_devices` opens everything at once and stops at the first
failure, which suits the CLI. The operator at the cell needs each device connected and
tested on its own, with a live readout and, when one fails, a sentence saying what to
check. So `DeviceBench` calls the same per-device openers (`open_indicator`, `open_rws`,
`open_egm`: the driver arguments are written there once), one device at a time, and
collects them into a `station.run.devices.Devices` for the procedure.

Riding out a device outage during collection is shared with the CLI: `station.collect.outage`.
Everything here blocks: call it from a worker thread, never from the UI thread.
"""

from __future__ import annotations

import contextlib
import dataclasses
import threading
import time
from dataclasses import dataclass
from typing import Any

from drivers.abb.rws import (
    RapidNotRunning,
    RwsConnectionError,
    RwsTimeout,
    RwsTlsError,
    RwsUnavailable,
    RwsUsageError,
    infer_rw,
)
from drivers.errors import AuthenticationError, DeviceError, DeviceTimeout, FakeFailed
from station import collect
from station import run as steps
from station.errors import StationError


@dataclass(frozen=True)
class DeviceStatus:
    """What the setup screen shows for one device."""

    name: str  # "indicator", "rws", "egm"
    ok: bool
    summary: str  # one line: what it is and where
    readout: str = ""  # live value
    error: str = ""  # the driver's one line (or, with ok, why the robot cannot be moved)
    hint: str = ""  # what the operator should check
    can_move: bool = True  # rws: the station can move the robot (RAPID running, motors on)


def indicator_hint(exc: BaseException, port: str, register_map: Any) -> str:
    """What to check when the indicator fails, in the operator's words."""
    m = register_map
    line = f"{m.baudrate} {m.bytesize}{m.parity}{m.stopbits} unit {m.unit}"
    text = str(exc)
    if "cannot open serial port" in text or "serial port failed" in text:
        return ("check that the USB-RS485 adapter is plugged in and that [indicator] port "
                "names it (ls /dev/ttyUSB* /dev/serial/by-id)")
    if isinstance(exc, DeviceTimeout):
        return (f"no reply from {port} at {line}: check the RS485 wiring (A/B, ground), "
                f"the indicator's power, its baud rate and unit id")
    if "exception" in text.lower() or "register map" in text:
        return (f"the indicator at {port} refused the request: check the register map "
                f"({m.name}: function {m.function:02d}, register {m.register})")
    if "CRC" in text or "garbled" in text:
        return (f"garbled replies on {port}: check the baud rate and parity ({line}), the "
                f"bus termination and that only one master is on the line")
    return f"check the indicator on {port} ({line}) and its register map {m.name}"


def rws_hint(exc: BaseException, url: str, password_env: str) -> str:
    """What to check when the controller fails."""
    if isinstance(exc, RwsTlsError):
        return "the controller's TLS certificate is not trusted: set [rws] ca_file or verify_tls"
    if isinstance(exc, RwsConnectionError | RwsTimeout):
        return ("check the Ethernet cable, that this PC is on the controller's network "
                "(service port 192.168.125.x) and [rws] url")
    if isinstance(exc, AuthenticationError):
        return (f"the controller refused the login: check [rws] user and the password in "
                f"the environment variable {password_env}")
    if isinstance(exc, RwsUnavailable):
        return "the controller is busy or out of RWS sessions: close other RWS clients, retry"
    if isinstance(exc, RapidNotRunning):
        return ("RAPID is not running: load StationMove, PP to main, motors on, AUTO mode, "
                "then start the program")
    if isinstance(exc, RwsUsageError):
        return f"check [rws] url ({url}) and rw (6 or 7)"
    return f"check the controller at {url} (RobotWare version, RWS enabled)"


def egm_hint(port: int, host: str) -> str:
    return (f"no EGM feedback on UDP {host}:{port}: check the controller's EGM transmission "
            f"(remote address = this PC, port {port}), that EGM is started, and the firewall")


class DeviceBench:
    """The cell's devices, opened and tested one at a time (see the module docstring).

    config: a `station.config.cell.CellConfig` whose ports/URL already point at the devices
    (for the virtual cell: at its fakes). Thread-safe enough for one worker at a time.
    """

    def __init__(self, config: Any, *, egm_listener: Any = None) -> None:
        self.config = config
        self.devices = steps.Devices()
        self.indicator = None  # IndicatorClient
        self.rws = None  # RwsClient
        self.egm = egm_listener  # EgmListener
        self.rapid_mover = None  # RapidRobotMover over the RWS session
        self._egm_given = egm_listener is not None
        self.lock = threading.RLock()
        self.status: dict[str, DeviceStatus] = {}

    # -- connecting --------------------------------------------------------------------------
    def connect_indicator(self) -> DeviceStatus:
        c = self.config.indicator
        try:
            register_map = self.config.register_map()
        except StationError as exc:
            return self._set(DeviceStatus("indicator", False, f"{c.port}", error=str(exc),
                                          hint="check [indicator] register_map in the cell file"))
        summary = f"{c.port}  {register_map.name}  ({register_map.baudrate} " \
                  f"{register_map.bytesize}{register_map.parity}{register_map.stopbits}, " \
                  f"unit {register_map.unit})"
        with self.lock:
            if self.indicator is not None:
                self.indicator.close()
                self.indicator = None
            client = None
            try:
                client = steps.open_indicator(self.config, register_map)
                length = client.read_length_mm()
            except DeviceError as exc:
                if client is not None:
                    client.close()
                if isinstance(exc, FakeFailed):
                    raise  # the virtual cell broke: no wiring advice (StationApp.stop_fatally)
                return self._set(DeviceStatus("indicator", False, summary, error=str(exc),
                                              hint=indicator_hint(exc, c.port, register_map)))
            self.indicator = self.devices.indicator = client
            self.devices.length = collect.sources.IndicatorLengthSource(client)
        return self._set(DeviceStatus("indicator", True, summary, readout=f"{length:.3f} mm"))

    def connect_rws(self, attended: bool = False) -> DeviceStatus:
        r = self.config.rws
        summary = f"{r.url}  RobotWare {r.rw or infer_rw(r.url)}"
        with self.lock:
            if self.rws is not None:
                self.rws.close()
                self.rws = None
            try:
                client = steps.open_rws(self.config)
            except DeviceError as exc:
                return self._set(DeviceStatus("rws", False, summary, error=str(exc),
                                              hint=rws_hint(exc, r.url, r.password_env)))
            try:
                status = self._rws_status(client, summary)
            except DeviceError as exc:
                client.close()
                return self._set(DeviceStatus("rws", False, summary, error=str(exc),
                                              hint=rws_hint(exc, r.url, r.password_env)))
            self.rws = client
            self.devices.rws = client
            # Kept even for attended runs: the operator may let the station drive (key g).
            self.rapid_mover = self.devices.rapid_mover = steps.rapid_mover(self.config, client)
            self.devices.mover = None if attended else self.rapid_mover
            if self.config.joint_source == "rws":
                self.devices.joints = steps.rws_joints(self.config, client)
        return self._set(status)

    def _rws_status(self, client: Any, summary: str) -> DeviceStatus:
        """The controller's state, mode, RAPID state (and joints if sampled over RWS);
        can_move False when the station could not move the robot (RAPID stopped, motors
        off), which only an attended run (the operator moves the robot) can live with."""
        r = self.config.rws
        state = client.controller_state()
        mode = client.operation_mode()
        running = client.rapid_running()
        readout = f"{state} {mode} RAPID {'running' if running else 'stopped'}"
        if self.config.joint_source == "rws":  # else the EGM line shows them
            readout += f"  {format_joints(client.joints_deg())}"
        if not running:
            return DeviceStatus("rws", True, summary, readout=readout, can_move=False,
                                error="RAPID is not running: the station cannot move the robot",
                                hint=rws_hint(RapidNotRunning(""), r.url, r.password_env))
        if state != "motoron":
            return DeviceStatus("rws", True, summary, readout=readout, can_move=False,
                                error=f"controller state is {state}: the station cannot move "
                                      "the robot",
                                hint="switch the motors on (FlexPendant or the cabinet's "
                                     "motors-on button)")
        return DeviceStatus("rws", True, summary, readout=readout)

    def connect_egm(self) -> DeviceStatus:
        e = self.config.egm
        if self.config.joint_source != "egm":
            return self._set(DeviceStatus("egm", True, "not used (joints sampled over RWS)",
                                          readout="-"))
        with self.lock:
            try:
                if self.egm is None:
                    self.egm = steps.open_egm(self.config)
                port = self.egm.port
                sample = self.egm.wait_sample(2.0)
            except DeviceError as exc:
                return self._set(DeviceStatus("egm", False, f"UDP {e.host}:{e.port}",
                                              error=str(exc), hint=egm_hint(e.port, e.host)))
            self.devices.joints = steps.egm_joints(self.config, self.egm)
            self.devices.egm = self.egm
        rate = self.egm.stats.rate_hz
        return self._set(DeviceStatus("egm", True, f"UDP {e.host}:{port}",
                                      readout=f"{rate:.0f} Hz  {format_joints(sample.joints_deg)}"))

    # -- live readout ------------------------------------------------------------------------
    def read_live(self) -> dict[str, DeviceStatus]:
        """Read every connected device once; statuses change when a device fails or returns."""
        with self.lock:
            if self.indicator is not None:
                old = self.status.get("indicator")
                try:
                    length = self.indicator.read_length_mm()
                    self._set(dataclasses.replace(old, ok=True, readout=f"{length:.3f} mm",
                                                  error="", hint=""))
                except FakeFailed:
                    raise
                except DeviceError as exc:
                    c = self.config.indicator
                    self._set(dataclasses.replace(old, ok=False, readout="", error=str(exc),
                                                  hint=indicator_hint(exc, c.port,
                                                                      self.indicator.register_map)))
            if self.rws is not None:
                old = self.status.get("rws")
                try:
                    self._set(self._rws_status(self.rws, old.summary))
                except DeviceError as exc:
                    r = self.config.rws
                    self._set(dataclasses.replace(old, ok=False, error=str(exc),
                                                  hint=rws_hint(exc, r.url, r.password_env)))
            if self.egm is not None and self.config.joint_source == "egm":
                old = self.status.get("egm")
                sample = self.egm.latest()
                age = None if sample is None else time.monotonic() - sample.time_s
                if sample is None or age > 1.0:
                    e = self.config.egm
                    self._set(dataclasses.replace(old, ok=False, error="EGM feedback stopped",
                                                  hint=egm_hint(self.egm.port, e.host)))
                else:
                    rate = self.egm.stats.rate_hz
                    self._set(dataclasses.replace(
                        old, ok=True, error="", hint="",
                        readout=f"{rate:.0f} Hz  {format_joints(sample.joints_deg)}"))
        return dict(self.status)

    def ready(self, attended: bool = False) -> bool:
        """Every device answers, and unattended, the station can move the robot."""
        need = ("indicator", "rws", "egm")
        if not all(self.status.get(n) is not None and self.status[n].ok for n in need):
            return False
        return attended or self.status["rws"].can_move

    def close(self) -> None:
        with self.lock:
            for closer in (getattr(self.indicator, "close", None), getattr(self.rws, "close", None),
                           None if self._egm_given else getattr(self.egm, "stop", None)):
                if closer is not None:
                    with contextlib.suppress(Exception):  # closing: carry on with the others
                        closer()
            self.indicator = self.rws = None
            self.egm = None if not self._egm_given else self.egm

    def _set(self, status: DeviceStatus) -> DeviceStatus:
        self.status[status.name] = status
        return status


def format_joints(joints: Any) -> str:
    """q1..q6 in deg, compact: "q 0.00 -12.50 ... deg"."""
    return "q " + " ".join(f"{float(v):.2f}" for v in joints) + " deg"
