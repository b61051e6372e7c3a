"""Which robot and nominal hook offset identification uses for a data file: one rule.

`station identify`, `station certify`, `station run` and the TUI all ask `geometry_for`.
A session that records its cell gives the cell's robot and [geometry] hook_mm; a
CSV, an imported session or a session without a cell gives the defaults (irb120, hook
0, 0, 0 mm). `--hook` / `--robot` override either, and `describe()` says which was used
so the output never hides it. `sigma` is the prior's 1-sigma of the anchor, hook and
cable zero: the cell's [geometry] *_sigma_mm, or "not known" without a cell
(station.identify.prior.GeometrySigma). The cell also gives the term families' inputs
(`station.model.terms`): the loads on the joints ([geometry] payload and cable pull)
and how the poses were approached (from below when the session ran unattended with
[collect] approach_deg, else in the order they follow each other); and a session's
repeated readings give the sensor's noise (`station.identify.adequacy`).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from station.config.session import SessionConfig, read_session_config
from station.identify.adequacy import SensorNoise, session_sensor_noise
from station.identify.prior import GeometrySigma
from station.identify.settings import Settings
from station.session.pose_files import is_session_path

DEFAULT_ROBOT = "irb120"
DEFAULT_HOOK_MM = (0.0, 0.0, 0.0)


@dataclass(frozen=True)
class IdentificationGeometry:
    """The robot and nominal hook offset (flange frame, mm) a fit starts from, and where
    each came from ("the session's cell", "--hook", "default")."""

    robot: str
    hook_mm: tuple[float, float, float]
    hook_origin: str
    robot_origin: str
    sigma: GeometrySigma = GeometrySigma()  # the identification prior of anchor, hook, l0
    loads: dict[str, Any] = field(default_factory=dict)  # Settings' payload and cable pull
    approach: str = "row order"  # "fixed": every pose approached from below
    sensor: SensorNoise = SensorNoise()  # the sensor's noise on a pose's length

    def settings(self, **fields: object) -> Settings:
        """The identification `Settings` on this geometry (robot, hook, its prior sigma,
        loads, approach, sensor noise) with the other `fields` as given (method, model,
        cv_folds, seed, ...; they override)."""
        given: dict[str, Any] = {
            "robot": self.robot, "hook_mm": self.hook_mm, "geometry_sigma": self.sigma,
            "approach": self.approach, "sensor_sigma_mm": self.sensor.sigma_mm,
            "sensor_sigma_source": self.sensor.source, **self.loads}
        given.update(fields)
        return Settings(**given)

    def with_sigma(self, *, anchor_mm: float | None = None, hook_mm: float | None = None,
                   cable_zero_mm: float | None = None) -> IdentificationGeometry:
        """This geometry with the prior sigmas given (mm) in place of its own; None keeps
        one (`station identify --anchor-sigma/--hook-sigma/--cable-zero-sigma`)."""
        s = self.sigma
        return replace(self, sigma=GeometrySigma(
            s.anchor_mm if anchor_mm is None else float(anchor_mm),
            s.hook_mm if hook_mm is None else float(hook_mm),
            s.cable_zero_mm if cable_zero_mm is None else float(cable_zero_mm)))

    def describe(self) -> str:
        hook = ", ".join(f"{v:g}" for v in self.hook_mm)
        return (f"hook {hook} mm ({self.hook_origin}), robot {self.robot} "
                f"({self.robot_origin})")


def identification_geometry(config: SessionConfig | None, *,
                            hook_mm: tuple[float, float, float] | None = None,
                            robot: str | None = None,
                            sensor: SensorNoise | None = None) -> IdentificationGeometry:
    """The rule (module docstring) for a session's config (None: not a session)."""
    cell = None if config is None else config.cell
    if hook_mm is not None:
        hook, hook_origin = tuple(float(v) for v in hook_mm), "--hook"
    elif cell is not None:
        hook, hook_origin = tuple(float(v) for v in cell.geometry.hook_mm), "the session's cell"
    else:
        hook, hook_origin = DEFAULT_HOOK_MM, "default: the data records no cell"
    if robot is not None:
        name, robot_origin = robot, "--robot"
    elif cell is not None:
        name, robot_origin = cell.robot, "the session's cell"
    else:
        name, robot_origin = DEFAULT_ROBOT, "default"
    sigma = GeometrySigma() if cell is None else GeometrySigma.from_geometry(cell.geometry)
    loads: dict[str, Any] = {}
    approach = "row order"
    if cell is not None:
        g = cell.geometry
        loads = {"payload_kg": g.payload_kg, "payload_com_mm": g.payload_com_mm,
                 "cable_force_n": g.cable_force_n, "cable_range_mm": g.cable_range_mm}
        collect = config.collect if config is not None else None
        if collect is not None and collect.approach_deg > 0 and not config.attended:
            approach = "fixed"
    return IdentificationGeometry(name, hook, hook_origin, robot_origin,  # type: ignore[arg-type]
                                  sigma, loads, approach, sensor or SensorNoise())


def geometry_for(path: str | Path, *, hook_mm: tuple[float, float, float] | None = None,
                 robot: str | None = None) -> IdentificationGeometry:
    """`identification_geometry` for the data file at `path` (a session is read for its
    configuration; a CSV has none)."""
    session = is_session_path(path)
    config = read_session_config(path) if session else None
    sensor = session_sensor_noise(path) if session else None
    return identification_geometry(config, hook_mm=hook_mm, robot=robot, sensor=sensor)
