"""The certify step: write a session's certificate and record it in the history."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from station.config.cell import CellConfig
from station.errors import StationError


def registry_location(given: str | None, cell: CellConfig) -> Any:
    """Where the certificate is recorded (station.registry.location: the option, the
    environment, the cell's [registry], the user's data folder)."""
    from station.registry import resolve

    return resolve(given, config_url=cell.registry.url, password_env=cell.registry.password_env)


def certify(session_path: Path, calibration: Any, settings: Any, out: Path, *,
            validation_session: Path | None = None, registry: Any = None,
            issued: Any = None, overwrite: bool = False, **options: Any) -> Any:
    """The certify step: write the certificate of `calibration` (made from the session with
    `settings`; None: identify now) into `out`, with the validation session's section when
    given, recorded in `registry` (`registry_location`; False: not recorded); the
    `station.certificate.certify.Issued`. `issued`: the issue time (default now);
    `options`: the rest of `write_certificate`'s (accept_rmse_mm, allow_incomplete,
    progress(text) for each slow stage).
    StationError when it cannot be written."""
    from station.certificate import write_certificate

    progress = options.pop("progress", None)
    written = write_certificate(session_path, calibration, out, settings=settings,
                                issued=issued, validation_session=validation_session,
                                overwrite=overwrite, progress=progress, **options)
    if registry is False:
        return written
    if progress is not None:
        progress("recording the certificate in the history")
    return record_certificate(written, session_path, registry)


def record_certificate(issued: Any, session_path: Path, registry: Any = None) -> Any:
    """Record an issued certificate in the registry (one transaction); the `Issued` with
    its entry. registry: a RegistryLocation, a URL or path, or None (STATION_REGISTRY or
    the user's data folder). A failure is a StationError naming the files written."""
    import dataclasses

    from station.registry import Registry, RegistryLocation, resolve
    from station.registry.records import certificate_record

    location = registry if isinstance(registry, RegistryLocation) else resolve(registry)
    entry, files = certificate_record(issued.certificate, issued.json_path, issued.pdf_path,
                                      issued.calibration_path, session_path)
    try:
        with Registry.open(location) as reg:
            entry_id = reg.record(entry, files)
        return dataclasses.replace(issued, registry_shown=f"{location.shown}, entry {entry_id}",
                                   registry_id=entry_id)
    except StationError as exc:
        raise StationError(
            f"certificate {issued.certificate_id} was written to {issued.json_path.parent} but "
            f"NOT recorded in the history: {exc}") from None


def certify_line(session_path: Path, calibration: Any, settings: Any, out: Path,
                 **options: Any) -> str:
    """`certify`, told in one line for the run's report (a failure is said, not raised:
    the calibrations are already written)."""
    try:
        issued = certify(session_path, calibration, settings, out, **options)
    except StationError as exc:
        return f"certificate: not written ({exc})"
    return f"certificate: {issued.pdf_path} and {issued.json_path}"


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
