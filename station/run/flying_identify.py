"""Identify a calibration from a stored flying collection (DIR/flying.h5).

`station run --sim --flying` calls it after its flight, and `station identify FLYING.h5`
on any stored one (a replay). From the stored streams: the clock offset and the sensor's
lag with the kinematics (`station.identify.timing`), then the calibration from the
readings paired at that timing (`station.identify.calibrate`: method `slm`, as the UKF's
one-reading updates are too slow for 10^4 readings; the cartesian model, as EGM gives the
controller's flange position). When that calibration keeps term families, the timing is
fitted again with them and the calibration repeated: lost motion flips with each joint's
direction of motion as a clock offset shifts it, so a geometric model lets the offset
take the lost motion. The calibration's envelope is the path's waypoints (readings
milliseconds apart would make the envelope's inside radius, their widest gap, next to
nothing) and its `timing` the identified one.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station.config.cell import CellConfig
from station.errors import StationError
from station.model.envelope import Envelope
from station.model.timing import JointStream

METHOD = "slm"
MODEL = "cartesian"
APPROACH = "row order"  # each reading approached as the path moves (lost motion flips with
# each joint's reversal), whatever [collect] approach_deg says of stop-and-go poses


@dataclass(frozen=True)
class FlyingFit:
    """What to identify with: term families, CV folds, seed, whether the clock offset is
    identified (False: the clocks taken as one), weights by cable speed, the sensor's
    rated cable speed (mm/s) and the reading noise for the adequacy test (mm; None: none
    given)."""

    terms: str | tuple[str, ...] = "auto"
    cv_folds: int = 10
    seed: int = 0
    identify_offset: bool = True
    weigh: bool = True
    max_cable_speed_mm_s: float | None = None
    sensor_sigma_mm: float | None = None


@dataclass(frozen=True)
class FlyingIdentified:
    calibration: Any  # station.model.calibration.Calibration
    timing: Any  # station.identify.timing.TimingFit
    stored: Any  # station.session.streams.StoredStreams
    settings: Any  # station.identify.calibrate.Settings of the calibration
    geometry: Any  # station.run.geometry.IdentificationGeometry they came from


def _geometry(config: CellConfig, fit: FlyingFit) -> Any:
    from station.config.session import SessionConfig
    from station.identify.adequacy import SensorNoise
    from station.run.geometry import identification_geometry

    noise = (None if fit.sensor_sigma_mm is None
             else SensorNoise(fit.sensor_sigma_mm, "the reading noise given"))
    return identification_geometry(SessionConfig(cell=config), sensor=noise)


def _settings(geometry: Any, fit: FlyingFit, **fields: Any) -> Any:
    given = {"method": METHOD, "model": MODEL, "cv_folds": fit.cv_folds, "seed": fit.seed,
             "terms": fit.terms, "approach": APPROACH} | fields
    return geometry.settings(**given)


def identify_flying(streams_path: Path, config: CellConfig, fit: FlyingFit, *,
                    stored: Any = None, report: Callable[[str], None] = print
                    ) -> FlyingIdentified:
    """The calibration of the flying collection in `streams_path` (module docstring);
    `stored`: its streams, already read (`read_streams`)."""
    from station.identify.calibrate import calibrate, identification_problem
    from station.identify.timing import START_LAG_MS, fit_timing
    from station.plan.flying import DEFAULT_MAX_CABLE_SPEED_MM_S
    from station.session.streams import read_streams

    stored = read_streams(streams_path) if stored is None else stored
    if not stored.complete:  # stopped early: identified as it stands
        report(f"{streams_path}: the flight was stopped before the end of its path; "
               f"identifying the {stored.readings.time_s.size} readings it stored")
    # the controller's times on the host's clock by the station's guess: the fit finds the
    # rest of the offset (an epoch clock against a monotonic one differ by decades)
    shift_s = stored.clock_offset_estimate_s
    stream = stored.stream if not shift_s else JointStream(
        stored.stream.time_s - shift_s, stored.stream.joints_deg, stored.stream.flange_mm)
    geometry = _geometry(config, fit)
    max_speed = (fit.max_cable_speed_mm_s or stored.plan.get("max_cable_speed_mm_s")
                 or DEFAULT_MAX_CABLE_SPEED_MM_S)

    def timing_fit(terms: Any, start_ms: tuple[float, float]) -> Any:
        quick = _settings(geometry, fit, method="lm", cv_folds=0, loss="linear",
                          terms=() if terms is None else terms.families)
        try:
            found = fit_timing(lambda data: identification_problem(data, quick, terms),
                               stream, stored.readings, max_speed_mm_s=max_speed,
                               start_ms=start_ms, identify_offset=fit.identify_offset,
                               weigh=fit.weigh, source=str(streams_path))
        except ValueError as exc:
            raise StationError(f"{streams_path}: {exc}") from None
        sigma = "held" if not fit.identify_offset else f"+- {found.offset_sigma_ms:.3f} ms"
        named = ", ".join(() if terms is None else terms.families) or "geometric model"
        report(f"timing ({named}): offset {shift_s * 1e3 + found.offset_ms:.3f} ms ({sigma}), lag "
               f"{found.lag_ms:.3f} +- {found.lag_sigma_ms:.3f} ms, jitter "
               f"{found.jitter_ms:.2f} ms; {found.readings_used} readings used, "
               f"{found.readings_dropped} dropped (cable faster than {max_speed:g} mm/s)")
        return found

    found = timing_fit(None, (0.0, START_LAG_MS))
    settings = _settings(geometry, fit)
    calibration = calibrate(found.pairing.data, settings)
    if calibration.terms is not None:  # the timing again with the terms the data chose
        found = timing_fit(calibration.terms, (found.offset_ms, found.lag_ms))
        calibration = calibrate(found.pairing.data, settings)
    found = dataclasses.replace(found, offset_ms=shift_s * 1e3 + found.offset_ms)
    calibration.extra["timing"] = found.to_json() | {
        "clock_offset_estimate_ms": shift_s * 1e3, "egm_clock": stored.egm_clock}
    waypoints = stored.plan.get("waypoints_deg")
    if waypoints:
        calibration.envelope = Envelope.from_joints(np.asarray(waypoints, float))
    calibration.robot_serial = config.identity.robot_serial
    calibration.controller = config.identity.controller or config.rws.url
    return FlyingIdentified(calibration, found, stored, settings, geometry)
