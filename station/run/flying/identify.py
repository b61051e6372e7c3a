"""Identify a calibration from a stored flying collection (DIR/flying.h5).

`station run --sim --flying` calls it after its flight, and `station identify FLYING.h5`
on any stored one (a replay). From the stored streams: the clock offset and the sensor's
lag with the kinematics (`station.identify.timing_fit`), then the calibration from the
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
from typing import TYPE_CHECKING

import numpy as np

from station.config.cell import CellConfig
from station.config.session import SessionConfig
from station.errors import StationError
from station.identify.adequacy import SensorNoise
from station.identify.calibrate import calibrate, identification_problem
from station.identify.settings import Settings
from station.identify.timing_fit import START_LAG_MS, TimingFit, fit_timing
from station.model.envelope import Envelope
from station.model.flight_timing import JointStream
from station.plan.flying import DEFAULT_MAX_CABLE_SPEED_MM_S
from station.run.geometry import IdentificationGeometry, identification_geometry
from station.session.streams import StoredStreams, read_streams

if TYPE_CHECKING:
    from station.model.calibration import Calibration
    from station.model.terms.termset import TermSet

METHOD = "slm"
MODEL = "cartesian"
APPROACH = "row order"  # each reading approached as the path moves (lost motion flips with
# each joint's reversal), whatever [collect] approach_deg says of stop-and-go poses


# The Settings a flight's calibration starts from: its method, model and approach; the
# term families, folds and seed are the run's (`FlyingFit`).
FLYING_FIT = Settings(method=METHOD, model=MODEL, approach=APPROACH)
FLYING_CHOICES = ("terms", "cv_folds", "seed")


@dataclass(frozen=True, init=False)
class FlyingFit:
    """What to identify with: `fit` the calibration's choices (FLYING_FIT with the run's
    term families, CV folds and seed, given as keywords: `FlyingFit(terms=..., seed=1)`),
    whether the clock offset is identified (False: the clocks taken as one), weights by
    cable speed, the sensor's rated cable speed (mm/s) and the reading noise for the
    adequacy test (mm; None: none given)."""

    fit: Settings
    identify_offset: bool
    weigh: bool
    max_cable_speed_mm_s: float | None
    sensor_sigma_mm: float | None

    def __init__(self, fit: Settings = FLYING_FIT, *, identify_offset: bool = True,
                 weigh: bool = True, max_cable_speed_mm_s: float | None = None,
                 sensor_sigma_mm: float | None = None, **choices: object) -> None:
        unknown = sorted(set(choices) - set(FLYING_CHOICES))
        if unknown:
            raise TypeError(f"FlyingFit: unknown option(s) {', '.join(unknown)}")
        given = {"fit": dataclasses.replace(fit, **choices) if choices else fit,
                 "identify_offset": identify_offset, "weigh": weigh,
                 "max_cable_speed_mm_s": max_cable_speed_mm_s,
                 "sensor_sigma_mm": sensor_sigma_mm}
        for name, value in given.items():
            object.__setattr__(self, name, value)


@dataclass(frozen=True)
class FlyingIdentified:
    calibration: Calibration
    timing: TimingFit
    stored: StoredStreams
    settings: Settings  # of the calibration
    geometry: IdentificationGeometry  # they came from


def _geometry(config: CellConfig, fit: FlyingFit) -> IdentificationGeometry:
    noise = (None if fit.sensor_sigma_mm is None
             else SensorNoise(fit.sensor_sigma_mm, "the reading noise given"))
    return identification_geometry(SessionConfig(cell=config), sensor=noise)


def _settings(geometry: IdentificationGeometry, fit: FlyingFit, **fields: object) -> Settings:
    """The Settings of `fit` on the cell's geometry, with `fields` in place of its own."""
    given = {"method": fit.fit.method, "model": fit.fit.model, "cv_folds": fit.fit.cv_folds,
             "seed": fit.fit.seed, "terms": fit.fit.terms, "approach": fit.fit.approach}
    return geometry.settings(**given | fields)


def identify_flying(streams_path: Path, config: CellConfig, fit: FlyingFit, *,
                    stored: StoredStreams | None = None,
                    report: Callable[[str], None] = print
                    ) -> FlyingIdentified:
    """The calibration of the flying collection in `streams_path` (module docstring);
    `stored`: its streams, already read (`read_streams`)."""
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

    def timing_fit(terms: TermSet | None, start_ms: tuple[float, float]) -> TimingFit:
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
    calibration.report.timing = found.to_json() | {
        "clock_offset_estimate_ms": shift_s * 1e3, "egm_clock": stored.egm_clock}
    waypoints = stored.plan.get("waypoints_deg")
    if waypoints:
        calibration.envelope = Envelope.from_joints(np.asarray(waypoints, float))
    calibration.robot_serial = config.identity.robot_serial
    calibration.controller = config.identity.controller or config.rws.url
    return FlyingIdentified(calibration, found, stored, settings, geometry)
