"""The identify step on a pose file: the geometry it records, the settings, the fit, the
robot identity stamped on the calibration.

`IdentifyRequest` is every option `station identify` offers: the fit's choices are a
`station.identify.settings.Settings` (method, folds, seed, prior, loss, outlier handling,
length sigma, term families, the prior's scale: `FIT_CHOICES`, declared there once), and
beside it what the session decides unless asked (model, robot, hook, the prior sigmas,
the sensor's noise). The TUI's identification screen fills in the same object from its
selectors, and `station run` and `station certify` make theirs, so one request gives one
CAL.json whichever front end asked.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

from station import session as session_store  # lazy (PEP 562): h5py for a flight only
from station.config.cell import config_from_json
from station.errors import StationError
from station.identify import calibrate as fitting  # the module: `fitting.calibrate(...)`
from station.identify.settings import Settings
from station.inputs.kinds import Kind, detect
from station.model.measurement import DEFAULT_MODEL, default_model
from station.run import flying  # lazy: a flight's identification loads when one is given
from station.run.geometry import IdentificationGeometry, geometry_for
from station.session.pose_files import load_poses, robot_identity

if TYPE_CHECKING:
    from station.identify.crossval import Progress
    from station.model.calibration import Calibration
    from station.model.data import PoseData

# The Settings fields a request chooses; the others come from the geometry of the data.
FIT_CHOICES = ("method", "cv_folds", "seed", "prior", "loss", "exclude_outliers",
               "length_sigma_mm", "terms", "prior_scale")
DEFAULT_FIT = Settings()


@dataclass(frozen=True, init=False)
class IdentifyRequest:
    """How to identify: `fit` the choices (FIT_CHOICES of a Settings; given one by one as
    keywords too, `IdentifyRequest(method="lm", cv_folds=4)`, and read as attributes,
    `request.method`). model None: the one default of every front end (`for_data`);
    robot / hook_mm None: the session's cell, else the defaults (`station.run.geometry`);
    the *_sigma_mm None: the cell's [geometry] prior sigmas; sensor_sigma_mm None: the
    session's repeated readings (a CSV: none)."""

    fit: Settings
    model: str | None
    robot: str | None
    hook_mm: tuple[float, float, float] | None
    anchor_sigma_mm: float | None
    hook_sigma_mm: float | None
    cable_zero_sigma_mm: float | None
    sensor_sigma_mm: float | None

    def __init__(self, fit: Settings = DEFAULT_FIT, *, model: str | None = None,
                 robot: str | None = None, hook_mm: tuple[float, float, float] | None = None,
                 anchor_sigma_mm: float | None = None, hook_sigma_mm: float | None = None,
                 cable_zero_sigma_mm: float | None = None,
                 sensor_sigma_mm: float | None = None, **choices: object) -> None:
        unknown = sorted(set(choices) - set(FIT_CHOICES))
        if unknown:
            raise TypeError(f"IdentifyRequest: unknown option(s) {', '.join(unknown)}")
        given = {"fit": replace(fit, **choices) if choices else fit, "model": model,
                 "robot": robot, "hook_mm": hook_mm, "anchor_sigma_mm": anchor_sigma_mm,
                 "hook_sigma_mm": hook_sigma_mm, "cable_zero_sigma_mm": cable_zero_sigma_mm,
                 "sensor_sigma_mm": sensor_sigma_mm}
        for name, value in given.items():
            object.__setattr__(self, name, value)

    def __getattr__(self, name: str) -> object:
        """The fit's choices as the request's own attributes (`request.method`)."""
        if name in FIT_CHOICES and "fit" in self.__dict__:
            return getattr(self.__dict__["fit"], name)
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def geometry(self, path: str | Path) -> IdentificationGeometry:
        """The `station.run.geometry.IdentificationGeometry` this request means for the
        data file at `path` (robot, hook and prior sigmas, and where each came from)."""
        return geometry_for(path, robot=self.robot, hook_mm=self.hook_mm).with_sigma(
            anchor_mm=self.anchor_sigma_mm, hook_mm=self.hook_sigma_mm,
            cable_zero_mm=self.cable_zero_sigma_mm)

    def for_data(self, data: PoseData) -> tuple[IdentifyRequest, str]:
        """This request with its model decided for the poses `data` (PoseData): as asked,
        else `station.model.measurement.default_model` (cartesian; joints for data without
        controller positions), and the note that says so ("" for the default itself)."""
        if self.model is not None:
            return self, ""
        model, note = default_model(data)
        return replace(self, model=model), note

    def settings(self, geometry: IdentificationGeometry) -> Settings:
        """The identification `Settings` (station.identify.settings) on `geometry` (model
        None: DEFAULT_MODEL; `for_data` decides it for the poses at hand)."""
        sensor = {} if self.sensor_sigma_mm is None else {
            "sensor_sigma_mm": self.sensor_sigma_mm, "sensor_sigma_source": "--sensor-sigma"}
        choices = {name: getattr(self.fit, name) for name in FIT_CHOICES}
        return geometry.settings(model=self.model or DEFAULT_MODEL, **choices, **sensor)


@dataclass(frozen=True)
class Identified:
    """One identification of a session: the calibration, the settings it was made with
    and the geometry they came from (`station.run.geometry`)."""

    calibration: Calibration
    settings: Settings
    geometry: IdentificationGeometry
    note: str = ""  # the model the data gave, when not the default ("" otherwise)


def identify_session(path: Path, request: IdentifyRequest, *,
                     out: Path | None = None, progress: Progress | None = None) -> Identified:
    """The identify step on a pose file (CSV or session): the poses, the geometry the
    request means for them, the fit, the robot identity stamped on the calibration,
    written to `out` when given. progress(text, fraction): the fit's stages as they start
    (`station.identify.calibrate.calibrate`). StationError for bad data or settings."""
    if detect(path) is Kind.FLIGHT:  # by its bytes: a CSV loads no HDF5 reader
        return _identify_flying(path, request, out)
    data = load_poses(path)  # a file that is not pose data is refused first
    request, note = request.for_data(data)
    geometry = request.geometry(path)
    settings = request.settings(geometry)
    calibration = fitting.calibrate(data, settings, progress=progress)
    identity = robot_identity(path)  # the session's robot: serial and controller
    calibration.robot_serial, calibration.controller = identity.robot_serial, identity.controller
    if out is not None:
        calibration.write(out)
    return Identified(calibration, settings, geometry, note)


def _identify_flying(path: Path, request: IdentifyRequest, out: Path | None) -> Identified:
    """A flying collection (DIR/flying.h5, `station.run.flying.identify`) on the cell its
    file stores; identified with its method and model, and the request's terms, folds,
    seed and sensor sigma."""
    method, model = flying.identify.METHOD, flying.identify.MODEL
    if request.model not in (None, model) or request.method not in (DEFAULT_FIT.method, method):
        raise StationError(f"{path}: a flying collection is identified with --method {method} "
                           f"and the {model} model (its readings' joints come with EGM's "
                           f"flange positions)")
    config = config_from_json(session_store.streams.read_streams(path).config,
                              f"{path}: its cell configuration")
    found = flying.identify.identify_flying(path, config, flying.identify.FlyingFit(
        terms=request.fit.terms, cv_folds=request.fit.cv_folds, seed=request.fit.seed,
        sensor_sigma_mm=request.sensor_sigma_mm), report=print)
    if out is not None:
        found.calibration.write(out)
    return Identified(found.calibration, found.settings, found.geometry,
                      f"a flying collection: {found.timing.readings_used} readings, clock "
                      f"offset {found.timing.offset_ms:.3f} ms, lag {found.timing.lag_ms:.3f} ms")
