"""Opening the cell's devices: one function per device, the driver arguments written once.

`connect_indicator`, `connect_rws` and `listen_egm` call the drivers' constructors with
explicit arguments (a probe, `station.run.probe`, gives them its command-line options);
`open_indicator`, `open_rws` and `open_egm` connect one device each from a
`station.config.cell.CellConfig`; `open_devices` connects all of them for the CLI and the
virtual cell (stopping at the first failure), and the TUI's setup screen calls the same
three one at a time (`station.tui.devices.DeviceBench`) to show each device's state. The
virtual cell is opened the same way, with a configuration that points at its fakes
(`station.run.sim_cell.config_on_cell`). What is opened is wrapped into the procedure's
sources (`station.collect.sources`) and collected in `Devices`.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable
from typing import TYPE_CHECKING

from drivers import indicator  # a lazy face: pymodbus loads when an indicator connects
from drivers.abb import egm, rws
from station.collect.sources import (
    EgmJointSource,
    IndicatorLengthSource,
    JointSource,
    LengthSource,
    RapidRobotMover,
    RobotMover,
    RwsJointSource,
)

if TYPE_CHECKING:
    from drivers.abb.egm import EgmListener
    from drivers.abb.rws import RwsClient
    from drivers.indicator import IndicatorClient, RegisterMap
    from station.config.cell import CellConfig

DEFAULT_SENSOR_MODEL = "drawstring cable sensor"


class Devices:
    """The sources of one cell; `close()` closes whatever was opened, newest first.

    mover None: attended (the operator moves the robot). `rapid_mover` is kept even then:
    the operator may let the station drive (the TUI's "go there")."""

    def __init__(self) -> None:
        self.length: LengthSource | None = None
        self.joints: JointSource | None = None
        self.mover: RobotMover | None = None
        self.rapid_mover: RobotMover | None = None
        self.indicator: IndicatorClient | None = None
        self.rws: RwsClient | None = None
        self.egm: EgmListener | None = None
        self.identity: dict = {}
        self._closers: list[Callable[[], object]] = []

    @property
    def station_mover(self) -> RobotMover | None:
        """The mover an unattended run drives: the configured one, else the StationMove
        handshake kept for the operator (a validation after an attended collection)."""
        return self.mover or self.rapid_mover

    def on_close(self, closer: Callable[[], object]) -> None:
        self._closers.append(closer)

    def close(self) -> None:
        while self._closers:
            closer = self._closers.pop()
            with contextlib.suppress(Exception):  # one failure must not keep the rest open
                closer()

    def __enter__(self) -> Devices:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


# -- one device each ---------------------------------------------------------------------------

def connect_indicator(port: str, register_map: RegisterMap, *, timeout_s: float, retries: int,
                      inter_frame_s: float | None = None) -> IndicatorClient:
    """An `IndicatorClient` on `port`, connected (DeviceError if not). inter_frame_s None:
    the RTU gap of the map's baud rate."""
    client = indicator.IndicatorClient(port, register_map, timeout_s=timeout_s, retries=retries,
                             inter_frame_s=inter_frame_s)
    client.connect()
    return client


def connect_rws(url: str, *, rw: int | None, user: str | None, password: str | None,
                verify_tls: bool | str, timeout_s: float) -> RwsClient:
    """An `RwsClient` logged in to the controller at `url` (DeviceError if not). rw None:
    7 for https://, 6 for http://; user/password None: the RobotWare default."""
    return rws.connect(url, rw=rw, user=user, password=password, verify_tls=verify_tls,
                       timeout_s=timeout_s)


def listen_egm(port: int, host: str) -> EgmListener:
    """An `EgmListener` on UDP host:port, started (feedback arrives when the controller
    streams to it); the caller stops it."""
    return egm.EgmListener(port, host=host).start()


def open_indicator(config: CellConfig, register_map: RegisterMap | None = None
                   ) -> IndicatorClient:
    """The cell's indicator ([indicator]), connected (DeviceError if not)."""
    c = config.indicator
    return connect_indicator(c.port, register_map or config.register_map(),
                             timeout_s=c.timeout_s, retries=c.retries,
                             inter_frame_s=c.inter_frame_s)


def open_rws(config: CellConfig) -> RwsClient:
    """The cell's controller ([rws]), logged in (DeviceError if not)."""
    r = config.rws
    return connect_rws(r.url, rw=r.rw, user=r.user, password=r.password(),
                       verify_tls=r.ca_file or r.verify_tls, timeout_s=r.timeout_s)


def open_egm(config: CellConfig) -> EgmListener:
    """The cell's EGM listener ([egm] host:port), started."""
    return listen_egm(config.egm.port, config.egm.host)


def rapid_mover(config: CellConfig, client: RwsClient) -> RapidRobotMover:
    """The StationMove handshake over an open RWS session ([rws] poll_s)."""
    return RapidRobotMover(rws.RapidMover(client, poll_s=config.rws.poll_s))


def rws_joints(config: CellConfig, client: RwsClient) -> RwsJointSource:
    return RwsJointSource(client, max_read_s=config.rws.max_read_s)


def egm_joints(config: CellConfig, listener: EgmListener) -> EgmJointSource:
    return EgmJointSource(listener, max_age_s=config.egm.max_age_s)


def cell_identity(config: CellConfig, register_map: RegisterMap, *, controller_url: str = "",
                  robotware: object = None) -> dict:
    """The session store's nested identity (`station.session`) for a cell: the robot model,
    the controller and RobotWare version as connected, the register map, and the serials,
    models and operator of the config's [identity] section ("" where it gives none)."""
    ident = config.identity
    return {
        "robot": {"model": config.robot, "serial": ident.robot_serial,
                  "controller": ident.controller or controller_url,
                  "robotware": "" if robotware is None else str(robotware)},
        "sensor": {"model": ident.sensor_model or DEFAULT_SENSOR_MODEL,
                   "serial": ident.sensor_serial,
                   "accuracy_mm": _number_text(ident.sensor_accuracy_mm),
                   "resolution_mm": _number_text(ident.sensor_resolution_mm),
                   "calibration_ref": ident.sensor_calibration_ref,
                   "calibration_due": ident.sensor_calibration_due},
        "indicator": {"model": ident.indicator_model or register_map.name,
                      "serial": ident.indicator_serial,
                      "register_map": {"name": register_map.name,
                                       "description": register_map.description}},
        "environment": {"ambient_temperature_c": _number_text(ident.ambient_temperature_c)},
        "operator": ident.operator,
    }


def _number_text(value: float | None) -> str:
    """A number for the session's string attributes ("" = not given)."""
    return "" if value is None else repr(float(value))


# -- all of them -------------------------------------------------------------------------------

def open_devices(config: CellConfig, *, attended: bool = False,
                 egm_listener: EgmListener | None = None) -> Devices:
    """Connect the indicator, RWS (always: moves and identity) and, when the joints come
    from EGM, the EGM listener (`egm_listener`: one already started, which the caller
    keeps and stops). Unattended, the mover is the StationMove handshake."""
    devices = Devices()
    try:
        register_map = config.register_map()
        devices.indicator = open_indicator(config, register_map)
        devices.on_close(devices.indicator.close)
        devices.length = IndicatorLengthSource(devices.indicator)
        devices.rws = open_rws(config)
        devices.on_close(devices.rws.close)
        devices.rapid_mover = rapid_mover(config, devices.rws)
        devices.mover = None if attended else devices.rapid_mover
        if config.joint_source == "egm":
            if egm_listener is None:
                egm_listener = open_egm(config)
                devices.on_close(egm_listener.stop)
            devices.egm = egm_listener
            devices.joints = egm_joints(config, egm_listener)
        else:
            devices.joints = rws_joints(config, devices.rws)
        devices.identity = cell_identity(config, register_map, controller_url=devices.rws.url,
                                         robotware=devices.rws.rw)
    except BaseException:
        devices.close()
        raise
    return devices
