"""Issue a certificate: identify from the session (or take a given calibration after
checking it belongs to the session), build the certificate dict, render the PDF, write
the JSON and the calibration it certifies (calibration.json, stamped with the session's
robot serial, controller and SHA-256). `station certify`, `station run` and the TUI all
call `write_certificate`.

A certificate is a record (station.inputs.outputs): a folder that holds one is refused
before any work, unless `overwrite` (--force), which moves the old certificate into
`archived/<UTC time>/` of the folder first (`Issued.archived` says where).
"""

from __future__ import annotations

import datetime as dt
import json
import os
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from station.certificate.document import validate_certificate, write_json_atomic
from station.certificate.model import (
    SessionFile,
    build_certificate,
    content_digest,
    stamp_identity,
)
from station.certificate.validation import validation_section
from station.certificate.verify import compare
from station.errors import StationError
from station.identify.calibrate import Settings, calibrate, prior_settings_from_json
from station.identify.drift import apply_recorded
from station.inputs.outputs import ARCHIVE_FOLDER, archive
from station.model.calibration import Calibration
from station.model.data import PoseData, validate
from station.model.digest import check_same_robot, sha256_file
from station.model.measurement import DEFAULT_MODEL
from station.model.parameters import HOOK
from station.session import Session, read_session

DEFAULT_ACCEPT_RMSE_MM = 0.3
DEFAULT_SETTINGS = Settings(method="ukf-slm", model=DEFAULT_MODEL, cv_folds=10, seed=0)
# How closely a given calibration must reproduce its own residuals on the session's poses
# to count as made from them (float noise only; any different pose moves them far more).
MATCH_TOLERANCE_MM = 1e-6
CALIBRATION_FILE = "calibration.json"


@dataclass(frozen=True)
class Issued:
    """What `write_certificate` wrote."""

    json_path: Path
    pdf_path: Path
    certificate: dict[str, Any]
    registry_shown: str = ""  # where it was recorded ("" = not recorded)
    registry_id: int | None = None
    archived: tuple[tuple[Path, Path], ...] = ()  # (old, new) of the certificate it replaced
    archived_id: str = ""  # that certificate's id ("" when none, or unreadable)

    @property
    def verdict(self) -> str:
        return self.certificate["acceptance"]["verdict"]

    @property
    def certificate_id(self) -> str:
        return self.certificate["certificate_id"]

    @property
    def calibration_path(self) -> Path:
        return self.json_path.with_name(CALIBRATION_FILE)

    @property
    def exit_code(self) -> int:
        """0 PASS, 1 FAIL or INCOMPLETE (a script gates on it)."""
        return 0 if self.verdict == "PASS" else 1


def load_session_checked(
    session_path: Path, allow_incomplete: bool
) -> tuple[Session, PoseData, SessionFile]:
    """(session, its poses, the file's name, hash and size); hashed before and after reading."""
    file = SessionFile.of(session_path)
    session = read_session(session_path)
    if session.n_poses == 0:
        raise StationError(f"{session_path}: the session has no poses to certify")
    if not session.complete and not allow_incomplete:
        raise StationError(
            f"{session_path}: the session is incomplete ({session.n_poses} of "
            f"{session.plan_joints_deg.shape[0]} planned poses); finish or resume it, or pass "
            "--allow-incomplete"
        )
    data = replace(session.pose_data(), source_sha256=file.sha256)
    validate(data)
    if sha256_file(session_path) != file.sha256:
        raise StationError(f"{session_path}: the file changed while it was read")
    return session, data, file


def settings_for(cal: Calibration, cv_folds: int, seed: int) -> Settings:
    """The settings a calibration was made with, as far as its JSON tells (method, model,
    robot, hook) plus the folds and seed, which it does not record."""
    return Settings(
        method=cal.method,
        model=cal.model,  # type: ignore[arg-type]
        cv_folds=cv_folds,
        seed=seed,
        robot=cal.robot,
        hook_mm=tuple(float(v) for v in cal.base_values[HOOK]),  # type: ignore[arg-type]
        exclude_outliers=True,  # equivalent when none were found; implied when some were
        **prior_settings_from_json(cal.report.settings or {}),
    )


def check_settings_match(cal: Calibration, settings: Settings) -> None:
    """StationError unless `settings` agree with what the calibration records."""
    hook = tuple(float(v) for v in cal.base_values[HOOK])
    for what, ours, theirs in (
        ("method", settings.method, cal.method),
        ("model", settings.model, cal.model),
        ("robot", settings.robot, cal.robot),
    ):
        if ours != theirs:
            raise StationError(f"the calibration was made with {what} {theirs}, not {ours}")
    if not np.allclose(hook, settings.hook_mm, rtol=0, atol=1e-9):
        raise StationError(f"the calibration was made with hook {hook} mm, not {settings.hook_mm}")


def check_made_from(cal: Calibration, data: PoseData, where: str) -> None:
    """StationError unless `cal` was identified from exactly these poses: from this file
    (when it names the file's SHA-256), the same count, and its parameters reproduce its
    stored per-pose residuals (after) on them. (The residuals before are not checked: with
    outliers, `calibrate` computes them with the anchor fitted before the outliers were
    excluded, which the calibration JSON does not keep.)"""
    if cal.n_poses != data.n_poses:
        raise StationError(
            f"{where}: the calibration was made from {cal.n_poses} poses, "
            f"the session has {data.n_poses}"
        )
    if cal.source_sha256 and data.source_sha256 and cal.source_sha256 != data.source_sha256:
        raise StationError(
            f"{where}: the calibration was identified from another file (SHA-256 "
            f"{cal.source_sha256[:12]}), not from this session ({data.source_sha256[:12]}); "
            "certify it with the session it was made from")
    if cal.model == "cartesian" and data.cartesian_mm is None:
        raise StationError(f"{where}: cartesian calibration, but the session has no x,y,z")
    data = apply_recorded(data, cal.report.drift)  # its residuals are after the drift
    stored = cal.residuals_after_mm
    if stored.shape != (data.n_poses,):
        raise StationError(f"{where}: the calibration has no per-pose residuals")
    residual = cal.predict_mm(data) - data.length_mm
    worst = int(np.argmax(np.abs(residual - stored)))
    if float(abs(residual[worst] - stored[worst])) > MATCH_TOLERANCE_MM:
        raise StationError(
            f"{where}: the calibration was not made from this session's poses (its residual "
            f"at pose {worst} is {stored[worst]:.4f} mm, the session gives "
            f"{residual[worst]:.4f} mm)"
        )


def write_certificate(
    session_path: str | Path,
    calibration: Calibration | None,
    out_dir: str | Path,
    *,
    settings: Settings | None = None,
    accept_rmse_mm: float = DEFAULT_ACCEPT_RMSE_MM,
    issued: dt.datetime | None = None,
    allow_incomplete: bool = False,
    check_reproducible: bool = True,
    overwrite: bool = False,
    validation: dict[str, Any] | None = None,
    validation_session: str | Path | None = None,
    progress: Callable[[str], None] | None = None,
    operator: str = "",
) -> Issued:
    """Write `out_dir/certificate.pdf` and `out_dir/certificate.json` for a session.

    calibration None: identify from the session with `settings` (default ukf-slm,
    cartesian, 10-fold CV, seed 0). A calibration given: it must have been made from this
    session's poses, and `settings` are the ones it was made with (default: its method,
    model, robot and hook with 10 folds, seed 0; StationError if they disagree with it);
    unless check_reproducible is False the identification is rerun to prove that
    `station verify` will reproduce it.
    issued: the issue time (default now, UTC); its date and the content make the id.
    overwrite: a certificate already in out_dir is archived (module docstring); without
    it, StationError before any work.
    validation: the validation section (station validate's figures) or None (verdict.py).
    validation_session: a validation session (V.h5) to compute that section from
    (station.certificate.validation; it must have applied this calibration).
    Recording it in the history is the run layer's (`station.run.certify.certify`).
    progress(text): each slow stage as it starts (identifying, the reproduction check, the
    validation section, the PDF).
    operator: who collected a session that records no operator (`certify --operator`;
    kept as added at certification); a session that records another is refused.
    """
    tell = progress or (lambda text: None)
    session_path, out_dir = Path(session_path), Path(out_dir)
    issued = (issued or dt.datetime.now(dt.UTC)).astimezone(dt.UTC).replace(microsecond=0)
    outputs = certificate_files(out_dir)
    _refuse_existing(outputs, overwrite)  # before the identification: fail fast
    session, data, file = load_session_checked(session_path, allow_incomplete)
    operator = check_operator(session, session_path, operator)
    given = calibration is not None
    if calibration is None:
        settings = settings or DEFAULT_SETTINGS
        if settings.cv_folds < 2:
            raise StationError("a certificate needs cross-validated figures: use --cv 2 or more")
        tell("identifying the parameters from the session")
        calibration = calibrate(data, settings)
    else:
        settings = settings or settings_for(calibration, 10, 0)
        check_given(calibration, settings, session, data, session_path)
    names = calibration.digests if given else ()  # before stamping: the digests of its file
    stamp_identity(calibration, session, file.sha256)
    if validation_session is not None:
        tell("reading the validation session")
        validation = validation_section(validation_session, calibration, aliases=names)
    cert = build_certificate(session, file, calibration, settings, accept_rmse_mm, issued,
                             validation=validation, operator_added=operator)
    if given and check_reproducible:
        tell("checking that the calibration reproduces from the session (identifying again)")
        _check_reproducible(cert, session, file, data, settings, accept_rmse_mm, issued,
                            validation, operator)
    return _write_files(cert, calibration, data, outputs, issued, overwrite, tell)


def check_operator(session: Session, session_path: Path, operator: str) -> str:
    """The operator to add to the certificate ("" when none is to be added): a session
    that records one keeps it (the same name given again adds nothing; another is
    StationError: the session is a record)."""
    operator = str(operator or "").strip()
    recorded = str((session.identity or {}).get("operator") or "").strip()
    if not operator or not recorded:
        return operator
    if operator != recorded:
        raise StationError(f"{session_path}: the session records operator {recorded!r}; "
                           f"--operator {operator!r} cannot replace it (a session is a record)")
    return ""


def check_given(calibration: Calibration, settings: Settings, session: Session,
                data: PoseData, session_path: Path) -> None:
    """StationError unless a given calibration was made from this session's poses, of its
    robot, with `settings`, and has cross-validated figures for the verdict."""
    check_made_from(calibration, data, str(session_path))
    same = check_same_robot(calibration.robot_serial,
                            (session.identity.get("robot") or {}).get("serial"),
                            other_robot=True)["same_robot"]
    if same is False:
        raise StationError(
            f"{session_path}: the calibration names robot serial "
            f"{calibration.robot_serial!r}, the session another; certify the calibration "
            "with the session it was made from")
    check_settings_match(calibration, settings)
    if calibration.cv_residuals_mm is None:
        raise StationError(
            "the calibration has no cross-validated figures; the verdict needs them "
            "(identify with --cv 2 or more)"
        )


def _write_files(cert: dict[str, Any], calibration: Calibration, data: PoseData,
                 outputs: tuple[Path, Path, Path], issued: dt.datetime,
                 overwrite: bool, tell: Callable[[str], None]) -> Issued:
    """calibration.json, certificate.pdf and certificate.json (`outputs`, the JSON last,
    each via a temporary file renamed into place); a certificate already there is refused,
    or archived first when `overwrite`. tell(text): the slow stage (the PDF) as it starts."""
    json_path, pdf_path, cal_path = outputs
    out_dir = json_path.parent
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise StationError(f"{out_dir}: cannot create directory ({exc.strerror or exc})") from None
    _refuse_existing(outputs, overwrite)  # again: another writer may have been quicker
    archived_id = _existing_id(json_path) if json_path.exists() else ""
    archived = tuple(archive(outputs))
    _write_calibration(calibration, cal_path)
    cert["calibration"].update(file=CALIBRATION_FILE, file_sha256=sha256_file(cal_path))
    tmp_pdf = out_dir / f".certificate.pdf.{os.getpid()}.tmp"
    from station.certificate.pdf import render_pdf  # matplotlib: only when writing

    tell("rendering the PDF")
    try:
        render_pdf(cert, data.joints_deg, tmp_pdf, issued)
        os.replace(tmp_pdf, pdf_path)
    except OSError as exc:
        tmp_pdf.unlink(missing_ok=True)
        raise StationError(f"{pdf_path}: cannot write ({exc.strerror or exc})") from None
    cert["pdf_sha256"] = sha256_file(pdf_path)
    cert["digest_sha256"] = content_digest(cert)
    validate_certificate(cert, str(json_path))
    write_json_atomic(cert, json_path)
    return Issued(json_path, pdf_path, cert, archived=archived, archived_id=archived_id)


def certificate_files(out_dir: Path) -> tuple[Path, Path, Path]:
    """certificate.json, certificate.pdf and calibration.json in `out_dir`."""
    return out_dir / "certificate.json", out_dir / "certificate.pdf", out_dir / CALIBRATION_FILE


def _refuse_existing(outputs: tuple[Path, Path, Path], overwrite: bool) -> None:
    """StationError when the folder holds a certificate (or part of one) and not overwrite,
    naming the certificate it holds."""
    json_path = outputs[0]
    if overwrite or not any(p.exists() for p in outputs):
        return
    held = _existing_id(json_path) if json_path.exists() else ""
    raise StationError(
        f"{json_path.parent}: already holds certificate {held or '(files of one)'}; a "
        "certificate is never replaced: choose another --out, or pass --force to move it into "
        f"{json_path.parent / ARCHIVE_FOLDER}/ and write the new one")


def _write_calibration(calibration: Calibration, path: Path) -> None:
    """CAL.json next to the certificate, via a temporary file renamed into place."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        calibration.write(tmp)
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise StationError(f"{path}: cannot write ({exc.strerror or exc})") from None


def _existing_id(path: Path) -> str:
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
        return str(doc.get("certificate_id", "")) if isinstance(doc, dict) else ""
    except (OSError, UnicodeDecodeError, ValueError):
        return ""


def _check_reproducible(
    cert: dict[str, Any],
    session: Session,
    file: SessionFile,
    data: PoseData,
    settings: Settings,
    accept_rmse_mm: float,
    issued: dt.datetime,
    validation: dict[str, Any] | None,
    operator: str = "",
) -> None:
    """Only for a given calibration: rerun it as `station verify` will and compare."""
    again = calibrate(data, settings)
    stamp_identity(again, session, file.sha256)
    rerun = build_certificate(session, file, again, settings, accept_rmse_mm, issued,
                              validation=validation, operator_added=operator)
    differences = compare(cert, rerun)
    if differences:
        raise StationError(
            f"the calibration does not reproduce from {file.name} with method "
            f"{settings.method}, model {settings.model}, cv {settings.cv_folds}, seed "
            f"{settings.seed} ({len(differences)} difference(s), first: {differences[0]}); "
            "pass the --cv and --seed it was identified with"
        )
