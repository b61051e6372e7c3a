"""The certify step: write a session's certificate and record it in the history."""

from __future__ import annotations

import dataclasses
import datetime as dt
import json
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from station import certificate  # lazy (PEP 562): its modules load when one is written
from station.certificate.verdict import verdict_report
from station.config.cell import CellConfig
from station.errors import StationError
from station.inputs.kinds import FLIGHT_NOT_CERTIFIED, is_flying_calibration
from station.model.calibration import Calibration, read_calibration
from station.model.digest import require_same_calibration, sha256_file
from station.registry import Registry, RegistryLocation, resolve
from station.registry.records import certificate_record
from station.run.geometry import IdentificationGeometry
from station.run.identify import IdentifyRequest
from station.session.pose_files import load_poses

if TYPE_CHECKING:
    from station.certificate.certify import Issued
    from station.identify.settings import Settings


def registry_location(given: str | None, cell: CellConfig) -> RegistryLocation:
    """Where the certificate is recorded (station.registry.location: the option, the
    environment, the cell's [registry], the user's data folder)."""
    return resolve(given, config_url=cell.registry.url, password_env=cell.registry.password_env)


def checked_registry(given: RegistryLocation | str | Path | None,
                     cell: CellConfig | None = None) -> RegistryLocation:
    """The registry a certificate will be recorded in (`registry_location`, or `given`
    as a location, URL or path; None: the environment's or the default), opened and
    written to once before any work: a missing folder or a registry that refuses a write
    is exit 2 before a device starts or a fit runs (docs/records.md)."""
    if isinstance(given, RegistryLocation):
        location = given
    elif cell is not None:
        location = registry_location(given, cell)
    else:
        location = resolve(given)
    Registry.check_writable(location)
    return location


def certify(session_path: Path, calibration: Calibration | None, settings: Settings,
            out: Path, *, validation_session: Path | None = None,
            registry: RegistryLocation | str | Path | bool | None = None,
            issued: dt.datetime | None = None, overwrite: bool = False,
            calibration_file: Path | None = None, **options: Any) -> Issued:
    """The certify step: write the certificate of `calibration` (made from the session with
    `settings`; None: identify now) into `out`, with the validation session's section when
    given, recorded in `registry` (`registry_location`; False: not recorded); the
    `station.certificate.certify.Issued`. `issued`: the issue time (default now);
    `calibration_file`: the file a front end shows the calibration as (the TUI's), which
    must still hold it (`check_calibration_file`); `options`: the rest of
    `write_certificate`'s (accept_rmse_mm, allow_incomplete, progress(text) for each slow
    stage).
    StationError when it cannot be written."""
    if calibration is not None and calibration_file is not None:
        check_calibration_file(calibration, calibration_file)
    progress = options.pop("progress", None)
    written = certificate.write_certificate(session_path, calibration, out, settings=settings,
                                issued=issued, validation_session=validation_session,
                                overwrite=overwrite, progress=progress, **options)
    if registry is False:
        return written
    if progress is not None:
        progress("recording the certificate in the history")
    return record_certificate(written, session_path, registry)


def check_calibration_file(calibration: Calibration, path: Path) -> None:
    """StationError unless the calibration file at `path` (when there is one) holds
    `calibration`: read as every consumer reads it (an edited file is refused), and the
    same digest, both named otherwise."""
    if not Path(path).exists():
        return
    on_file = read_calibration(path)
    require_same_calibration(
        on_file.digests, calibration.digests, used_what=f"{path} holds calibration",
        certified_what="the calibration identified is",
        advice="identify again, or certify the file with station certify --cal")


@dataclass(frozen=True)
class CertifyRequest:
    """What `station certify` was asked for: identify from the session with `identify`
    (its method, model, folds, seed, prior, robot and hook), or certify the calibration at
    `calibration_path` (made from this session: its method, model, robot and hook, with
    the folds and seed of `identify`)."""

    identify: IdentifyRequest = IdentifyRequest()
    calibration_path: Path | None = None
    accept_rmse_mm: float = 0.3
    allow_incomplete: bool = False
    overwrite: bool = False
    registry: str | None = None  # None: STATION_REGISTRY, the user's data folder
    validation_session: Path | None = None
    operator: str = ""  # who collected a session that records no operator (--operator)


@dataclass(frozen=True)
class Certified:
    """The certificate issued (`station.certificate.certify.Issued`, with its registry
    entry), the geometry the identification used (None: a given calibration's own), and
    the lines to show beside the verdict: the default model's note for data without
    controller positions, a given calibration's missing-digest warning ("" when none)."""

    issued: Issued
    geometry: IdentificationGeometry | None = None
    note: str = ""
    warning: str = ""


def certify_session(session_path: Path, request: CertifyRequest, out: Path) -> Certified:
    """The certify step as `station certify` runs it: the settings of the request (or of
    the given calibration), the certificate written into `out`, recorded in the history."""
    registry = checked_registry(request.registry)  # before the fit
    # the session's geometry: robot, hook and the prior sigmas of its [geometry]
    geometry, calibration, note, warning = request.identify.geometry(session_path), None, "", ""
    if request.calibration_path is not None:
        calibration = read_calibration(request.calibration_path)  # exit 2 when edited
        if is_flying_calibration(calibration):
            raise StationError(f"{request.calibration_path}: identified from a flight; "
                               f"{FLIGHT_NOT_CERTIFIED}")
        warning = calibration.digest_warning
        # method, model, robot and hook are the calibration's; folds and seed as given
        settings = certificate.certify.settings_for(calibration, request.identify.cv_folds,
                                                    request.identify.seed)
        geometry = None
    else:
        identify, note = request.identify.for_data(load_poses(session_path))
        settings = identify.settings(geometry)
    issued = certify(session_path, calibration, settings, out,
                     accept_rmse_mm=request.accept_rmse_mm,
                     allow_incomplete=request.allow_incomplete, overwrite=request.overwrite,
                     registry=registry, validation_session=request.validation_session,
                     operator=request.operator)
    return Certified(issued, geometry, note, warning)


def record_certificate(issued: Issued, session_path: Path,
                       registry: RegistryLocation | str | Path | None = None) -> Issued:
    """Record an issued certificate in the registry (one transaction, with where the
    certificate it archived went); the `Issued` with its entry. registry: a
    RegistryLocation, a URL or path, or None (STATION_REGISTRY or the user's data folder).
    A failure is a StationError naming the files written."""
    location = registry if isinstance(registry, RegistryLocation) else resolve(registry)
    entry, files = certificate_record(issued.certificate, issued.json_path, issued.pdf_path,
                                      issued.calibration_path, session_path)
    moves = [(old, new, sha256_file(new)) for old, new in issued.archived]  # --force
    try:
        with Registry.open(location) as reg:
            entry_id = reg.record(entry, files, moves=moves)
        return dataclasses.replace(issued, registry_shown=f"{location.shown}, entry {entry_id}",
                                   registry_id=entry_id)
    except StationError as exc:
        raise StationError(
            f"certificate {issued.certificate_id} was written to {issued.json_path.parent} but "
            f"NOT recorded in the history: {exc}") from None


def certify_reported(session_path: Path, calibration: Calibration | None, settings: Settings,
                     out: Path, *, report: Callable[[str], object] = print,
                     **options: Any) -> Issued | None:
    """`certify` for the run: its verdict and files told to `report`, as `station
    certify` prints them; the `Issued`, or None when it could not be written (said, not
    raised: the calibrations are already written)."""
    try:
        issued = certify(session_path, calibration, settings, out, **options)
    except StationError as exc:
        report(f"certificate: not written ({exc})")
        return None
    for line in verdict_report(issued.certificate):
        report(line)
    report(f"certificate: {issued.pdf_path} and {issued.json_path}"
           + (f", recorded in the history: {issued.registry_shown}"
              if issued.registry_shown else ""))
    return issued


def validation_session_for(calibration_path: Path | None, validation_json: Path,
                           validation_session: Path) -> Path | None:
    """`validation_session` when the finished validation run `validation_json` describes
    (station.validate.evaluation) applied the calibration file at `calibration_path` (the same
    digest), else None: a certificate carries its own calibration's validation only."""
    if calibration_path is None or not (validation_json.is_file()
                                        and validation_session.is_file()):
        return None
    try:
        applied = json.loads(validation_json.read_text(encoding="utf-8"))["calibration_digest"]
        ours = json.loads(Path(calibration_path).read_text(encoding="utf-8"))["digest"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    return validation_session if applied and applied == ours else None
