"""The cell configuration: one TOML file naming the devices, the geometry and the tolerances.

Sections (fixtures/cells/sim.toml and irb120-cell.toml are complete examples):

  [cell]       name, robot (key or robot TOML path)
  [indicator]  port, register_map (a built-in name such as "generic-float32", or a TOML
               path relative to this file), timeout_s, retries, inter_frame_s (default:
               the RTU silent interval of the baud rate)
  [rws]        url, rw (6|7), user, password_env (the NAME of the environment variable
               that holds the password: never the password itself), verify_tls, ca_file,
               timeout_s, poll_s
  [egm]        port (UDP port the controller streams to; 0 = none), host, max_age_s
  [joints]     source: "egm" or "rws" (where joint angles are sampled from)
  [geometry]   anchor_mm, hook_mm, cable_zero_mm, cable_range_mm (nominal values), and
               anchor_sigma_mm, hook_sigma_mm, cable_zero_sigma_mm (1-sigma uncertainty
               of those nominal values: the identification prior); the loads on the
               joints (joint compliance): payload_kg and payload_com_mm (the hook bracket,
               flange frame), cable_force_n (the sensor's spring force at the two ends of
               cable_range_mm, N)
  [workspace]  station.plan.design.Workspace fields
  [collect]    station.collect.settings.CollectSettings fields
  [identity]   what the certificate names (all optional strings): robot_serial, controller
               (name/serial of the controller cabinet; default: the RWS URL),
               sensor_model, sensor_serial, indicator_model (default: the register map's
               name), indicator_serial, operator (default name; --operator overrides it),
               sensor_accuracy_mm and sensor_resolution_mm (the sensor's data sheet figures,
               for the certificate's uncertainty budget), sensor_calibration_ref and
               sensor_calibration_due (the sensor's own calibration certificate and its due
               date), ambient_temperature_c
  [registry]   url (the calibration history: an SQLite path or postgresql://user@host/db;
               STATION_REGISTRY and --registry override it), password_env (the NAME of the
               environment variable with the PostgreSQL password)
  [check]      watch_mm, recalibrate_mm (drift-check thresholds on the RMS length error;
               default: the calibration's CV RMSE x 2 and x 4), n_poses
  [sim]        the virtual cell: seed, time_scale, length_noise_mm, joint_resolution_deg,
               flange_resolution_mm, rws_dialect, egm_rate_hz, speed_deg_s,
               min_duration_s, vibration_deg, vibration_hz, vibration_tau_s, faults
  [errors]     the virtual cell's non-geometric errors (`station.sim.errors`), all off by
               default: compliance, stiffness_spread, link_mass_error, cable_force_error,
               backlash_deg, thermal_rise_k, expansion_per_k, sensor_scale_ppm, exit_mm,
               repeatability_mm (fixtures/cells/sim-real.toml sets them, with sources)

Unknown sections and keys are errors (they are usually typos). Every problem is one
`StationError` line naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import math
import os
import tomllib
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from station.collect.settings import CollectSettings
from station.errors import StationError
from station.inputs.config import check_cell_config
from station.inputs.files import read_small_text
from station.inputs.register_map import resolve_register_map
from station.plan.design import PlanSettings, Workspace

if TYPE_CHECKING:
    from drivers.indicator import RegisterMap

PASSWORD_ENV = "STATION_RWS_PASSWORD"
FIXTURES_DIR = Path(__file__).resolve().parents[2] / "fixtures"


@dataclass(frozen=True)
class IndicatorConfig:
    port: str = "/dev/ttyUSB0"
    register_map: str = "generic-float32"
    timeout_s: float = 0.2
    retries: int = 3
    inter_frame_s: float | None = None  # None: the Modbus RTU silent interval of the baud rate


@dataclass(frozen=True)
class RwsConfig:
    url: str = "http://192.168.125.1"
    rw: int | None = None
    user: str | None = None
    password_env: str = PASSWORD_ENV
    verify_tls: bool = True
    ca_file: str | None = None
    timeout_s: float = 5.0
    poll_s: float = 0.02
    max_read_s: float = 0.1

    def password(self) -> str | None:
        """The password from the environment variable `password_env` (None: the default)."""
        return os.environ.get(self.password_env) if self.password_env else None


@dataclass(frozen=True)
class EgmConfig:
    port: int = 0
    host: str = "0.0.0.0"
    max_age_s: float = 0.02


@dataclass(frozen=True)
class GeometryConfig:
    anchor_mm: tuple[float, float, float] = (400.0, -300.0, 0.0)
    hook_mm: tuple[float, float, float] = (25.0, 0.0, 45.0)
    cable_zero_mm: float = -50.0
    cable_range_mm: tuple[float, float] = (100.0, 1000.0)
    # 1-sigma uncertainty of the values above (station.identify.prior): a tape measurement.
    anchor_sigma_mm: float = 10.0
    hook_sigma_mm: float = 5.0
    cable_zero_sigma_mm: float = 5.0
    # loads on the joints (station.model.terms.statics): 0 = not known / none
    payload_kg: float = 0.0
    payload_com_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    cable_force_n: tuple[float, float] = (0.0, 0.0)

    def range_margin_mm(self) -> float:
        """How far inside the sensor's range the plan keeps the nominal cable length: 3
        sigma of the length error the anchor, hook and cable-zero tolerances allow (each
        moves the length by at most its own offset)."""
        return 3.0 * math.sqrt(self.anchor_sigma_mm ** 2 + self.hook_sigma_mm ** 2
                               + self.cable_zero_sigma_mm ** 2)


@dataclass(frozen=True)
class IdentityConfig:
    """[identity]: serial numbers and models for the session and certificate ("" = not given)."""

    robot_serial: str = ""
    controller: str = ""  # "" = the RWS URL
    sensor_model: str = ""
    sensor_serial: str = ""
    indicator_model: str = ""  # "" = the register map's name
    indicator_serial: str = ""
    operator: str = ""
    sensor_accuracy_mm: float | None = None  # +/- limit of error of the sensor, mm
    sensor_resolution_mm: float | None = None  # readout resolution, mm
    sensor_calibration_ref: str = ""  # the sensor's own calibration certificate
    sensor_calibration_due: str = ""  # its due date (ISO date)
    ambient_temperature_c: float | None = None

    def __post_init__(self) -> None:
        for name in ("sensor_accuracy_mm", "sensor_resolution_mm", "ambient_temperature_c"):
            value = getattr(self, name)
            if value is not None and (isinstance(value, bool) or not isinstance(value, float)):
                raise ValueError(f"{name} must be a number, got {value!r}")
        for name in ("sensor_accuracy_mm", "sensor_resolution_mm"):
            value = getattr(self, name)
            if value is not None and not value >= 0:
                raise ValueError(f"{name} must be >= 0, got {value!r}")


@dataclass(frozen=True)
class RegistryConfig:
    """[registry]: where the calibration history is (station.registry.location)."""

    url: str = ""
    password_env: str = "STATION_REGISTRY_PASSWORD"


@dataclass(frozen=True)
class CheckConfig:
    """[check]: the drift check's thresholds (None: the calibration's CV RMSE x 2 and x 4)."""

    watch_mm: float | None = None
    recalibrate_mm: float | None = None
    n_poses: int = 10


@dataclass(frozen=True)
class SimConfig:
    seed: int = 0
    time_scale: float = 1.0
    length_noise_mm: float = 0.02
    joint_resolution_deg: float = 0.01
    flange_resolution_mm: float = 0.01
    rws_dialect: str = "rw6"
    egm_rate_hz: float = 250.0
    speed_deg_s: float = 60.0
    min_duration_s: float = 0.3
    vibration_deg: float = 0.03
    vibration_hz: float = 6.0
    vibration_tau_s: float = 0.2
    faults: str = ""


@dataclass(frozen=True)
class ErrorsConfig:
    """[errors]: the virtual cell's non-geometric errors (`station.sim.errors`); 0 = off."""

    compliance: float = 0.0  # joint compliance, x the robot file's typical 1 / stiffness
    stiffness_spread: float = 0.3  # each joint's stiffness within +-this of the typical
    link_mass_error: float = 0.0  # 1-sigma relative error of the link masses (robot file)
    cable_force_error: float = 0.0  # 1-sigma relative error of [geometry] cable_force_n
    backlash_deg: float = 0.0  # lost motion per joint, drawn in [0.5, 1] x this
    thermal_rise_k: float = 0.0  # link temperature rise over a collection, K
    expansion_per_k: float = 23.0e-6  # linear expansion of the links, 1/K (aluminium)
    sensor_scale_ppm: float = 0.0  # sensor scale error, drawn in [0.5, 1] x this, +-
    exit_mm: float = 0.0  # the exit point's motion on its guide, 1-sigma per entry, mm
    repeatability_mm: float = 0.0  # ISO 9283 pose repeatability RP of the robot, mm
    transmission_arcmin: float = 0.0  # strain-wave gears' transmission error, amplitude
    transmission_period_deg: float = 3.6  # its period in the output angle (360 / ratio)

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if not (isinstance(value, float) and math.isfinite(value) and value >= 0):
                raise ValueError(f"{f.name} must be a finite number >= 0, got {value!r}")
        if self.stiffness_spread >= 1.0:
            raise ValueError("stiffness_spread must be below 1")
        if not self.transmission_period_deg > 0:
            raise ValueError("transmission_period_deg must be > 0")

    @property
    def active(self) -> bool:
        return any(getattr(self, name) for name in (
            "compliance", "backlash_deg", "thermal_rise_k", "sensor_scale_ppm", "exit_mm",
            "repeatability_mm", "transmission_arcmin"))


@dataclass(frozen=True)
class CellConfig:
    """A whole cell configuration (see the module docstring)."""

    name: str = "cell"
    robot: str = "irb120"
    indicator: IndicatorConfig = field(default_factory=IndicatorConfig)
    rws: RwsConfig = field(default_factory=RwsConfig)
    egm: EgmConfig = field(default_factory=EgmConfig)
    joint_source: str = "rws"
    geometry: GeometryConfig = field(default_factory=GeometryConfig)
    workspace: Workspace = field(default_factory=Workspace)
    collect: CollectSettings = field(default_factory=CollectSettings)
    sim: SimConfig = field(default_factory=SimConfig)
    errors: ErrorsConfig = field(default_factory=ErrorsConfig)
    identity: IdentityConfig = field(default_factory=IdentityConfig)
    registry: RegistryConfig = field(default_factory=RegistryConfig)
    check: CheckConfig = field(default_factory=CheckConfig)
    path: str = ""

    def plan_settings(self, n: int = 120, seed: int = 0) -> PlanSettings:
        g = self.geometry
        return PlanSettings(n=n, robot=self.robot, anchor_mm=g.anchor_mm, hook_mm=g.hook_mm,
                            cable_zero_mm=g.cable_zero_mm, cable_range_mm=g.cable_range_mm,
                            cable_range_margin_mm=round(g.range_margin_mm(), 1),
                            workspace=self.workspace, seed=seed)

    def collect_settings(self) -> CollectSettings:
        """[collect] with the cable range of [geometry]."""
        return dataclasses.replace(self.collect, cable_range_mm=self.geometry.cable_range_mm)

    def register_map(self) -> RegisterMap:
        """The indicator's `RegisterMap` (built-in name or TOML path)."""
        base = Path(self.path).parent if self.path else Path.cwd()
        where = f"{self.path or 'config'}: [indicator] register_map"
        return resolve_register_map(self.indicator.register_map, where, base)

    def to_json(self) -> dict[str, Any]:
        """The configuration as stored in a session (no secrets: only the env var name)."""
        return _jsonable(dataclasses.asdict(self))


def _jsonable(value: Any) -> Any:
    if isinstance(value, dict):
        return {k: _jsonable(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_jsonable(v) for v in value]
    return value


# -- parsing -----------------------------------------------------------------------------------

_SECTIONS: dict[str, type] = {
    "indicator": IndicatorConfig,
    "rws": RwsConfig,
    "egm": EgmConfig,
    "geometry": GeometryConfig,
    "workspace": Workspace,
    "collect": CollectSettings,
    "sim": SimConfig,
    "errors": ErrorsConfig,
    "identity": IdentityConfig,
    "registry": RegistryConfig,
    "check": CheckConfig,
}


def _coerce(where: str, value: Any, default: Any, annotation: str) -> Any:
    """Check one TOML value against the field's default/annotation; lists become tuples."""
    if isinstance(value, list):
        if not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value):
            raise StationError(f"{where}: expected a list of numbers, got {value!r}")
        if isinstance(default, tuple) and len(default) != len(value):
            raise StationError(f"{where}: expected {len(default)} numbers, got {len(value)}")
        return tuple(float(v) for v in value)
    if isinstance(default, tuple):
        raise StationError(f"{where}: expected a list of {len(default)} numbers, got {value!r}")
    if "float" in annotation and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, bool) and not isinstance(value, bool):
        raise StationError(f"{where}: expected true or false, got {value!r}")
    if isinstance(default, float) and not isinstance(value, int | float):
        raise StationError(f"{where}: expected a number, got {value!r}")
    if isinstance(default, int) and not isinstance(default, bool) and (
        not isinstance(value, int) or isinstance(value, bool)
    ):
        raise StationError(f"{where}: expected an integer, got {value!r}")
    if isinstance(default, str) and not isinstance(value, str):
        raise StationError(f"{where}: expected a string, got {value!r}")
    return value


def _section(path: str, name: str, cls: type, table: Any) -> Any:
    if not isinstance(table, dict):
        raise StationError(f"{path}: [{name}] must be a table")
    fields = {f.name: f for f in dataclasses.fields(cls)}
    unknown = sorted(set(table) - set(fields))
    if unknown:
        raise StationError(
            f"{path}: [{name}] unknown key(s) {', '.join(unknown)} (known: {', '.join(fields)})"
        )
    defaults = cls()
    values = {
        key: _coerce(
            f"{path}: [{name}] {key}", value, getattr(defaults, key), str(fields[key].type)
        )
        for key, value in table.items()
    }
    if "password" in table:
        raise StationError(f"{path}: [{name}] never put a password in the file")
    try:
        return cls(**values)
    except (TypeError, ValueError) as exc:
        raise StationError(f"{path}: [{name}] {exc}") from None


def section_from_json(path: str, name: str, cls: type, table: Any) -> Any:
    """One settings dataclass `cls` from its table, checked as the TOML's [name] is."""
    return _section(path, name, cls, table)


def config_from_json(doc: dict[str, Any], where: str = "session config") -> CellConfig:
    """Rebuild a `CellConfig` from its `to_json()` form (as stored in a session)."""
    if not isinstance(doc, dict):
        raise StationError(f"{where}: the cell configuration is not a mapping")
    sections = {
        name: _section(where, name, cls, doc.get(name, {})) for name, cls in _SECTIONS.items()
    }
    config = CellConfig(
        name=str(doc.get("name", "cell")),
        robot=str(doc.get("robot", "irb120")),
        joint_source=str(doc.get("joint_source", "rws")),
        path=str(doc.get("path", "")),
        **sections,
    )
    check_cell_config(config, where)
    return config


def load_config(path: str | Path | None) -> CellConfig:
    """Load and check a cell TOML (None: the defaults of the virtual cell)."""
    if path is None:
        return load_config(FIXTURES_DIR / "cells" / "sim.toml") if (
            FIXTURES_DIR / "cells" / "sim.toml").is_file() else CellConfig()
    path = Path(path)
    if not path.exists():
        raise StationError(f"{path}: no such cell configuration file")
    try:
        doc = tomllib.loads(read_small_text(path, "a cell configuration TOML file"))
    except tomllib.TOMLDecodeError as exc:
        raise StationError(f"{path}: not valid TOML ({exc})") from None
    where = str(path)
    known = {"cell", "joints", *_SECTIONS}
    unknown = sorted(set(doc) - known)
    if unknown:
        raise StationError(
            f"{where}: unknown section(s) {', '.join(unknown)} "
            f"(known: {', '.join(sorted(known))})"
        )
    cell = doc.get("cell", {})
    if not isinstance(cell, dict) or set(cell) - {"name", "robot"}:
        raise StationError(f"{where}: [cell] takes name and robot only")
    joints = doc.get("joints", {})
    if not isinstance(joints, dict) or set(joints) - {"source"}:
        raise StationError(f"{where}: [joints] takes source only")
    source = joints.get("source", "rws")
    if source not in ("rws", "egm"):
        raise StationError(f"{where}: [joints] source must be \"rws\" or \"egm\", got {source!r}")
    if "password" in doc.get("rws", {}):
        raise StationError(
            f"{where}: [rws] password: never put the password in the file; set password_env "
            f"to the name of an environment variable that holds it"
        )
    if "cable_range_mm" in doc.get("collect", {}):
        raise StationError(f"{where}: [collect] cable_range_mm belongs in [geometry]")
    sections = {
        name: _section(where, name, cls, doc.get(name, {})) for name, cls in _SECTIONS.items()
    }
    config = CellConfig(
        name=str(cell.get("name", path.stem)),
        robot=str(cell.get("robot", "irb120")),
        joint_source=source,
        path=str(path),
        **sections,
    )
    check_cell_config(config, where)  # types first: the checks below compare values
    if config.rws.rw not in (None, 6, 7):
        raise StationError(f"{where}: [rws] rw must be 6 or 7")
    if config.sim.rws_dialect not in ("rw6", "rw7"):
        raise StationError(f"{where}: [sim] rws_dialect must be \"rw6\" or \"rw7\"")
    if not config.sim.time_scale > 0:
        raise StationError(f"{where}: [sim] time_scale must be > 0")
    return config
