"""Check a certificate against its session: hash, identity, provenance and every figure.

`verify_certificate` recomputes the session's SHA-256, reads the session, reruns the
identification with the settings the certificate records (method, model, CV folds, seed,
robot, hook, outlier screening: deterministic), rebuilds the certificate dict with the
certificate's own issue time and threshold, and compares it field by field. Figures are
rounded by the same rule on both sides (`figures`), so they are compared exactly.

Not compared (notes only): the software versions and the session's file name. Also checked:
the certificate's content digest (any edit of the JSON after issue) and, when
certificate.pdf lies next to the JSON, that it is the PDF issued with it.

A certificate issued before issue 24 (no `certificate_id_rule`) is checked as it was made:
its id by `legacy_certificate_id`, and its calibration digest, which covered the fit's run
time and so never reproduces, is not compared (a note says so).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from station.certificate.document import read_certificate
from station.certificate.model import (
    SessionFile,
    build_certificate,
    content_digest,
    legacy_certificate_id,
    parse_issued,
    settings_from_json,
    stamp_identity,
)
from station.certificate.validation import validation_section
from station.errors import StationError
from station.identify.calibrate import calibrate
from station.model.digest import sha256_file
from station.session import read_session
from station.session.reader import open_h5

NOT_COMPARED = {
    ("pdf_sha256",),
    ("digest_sha256",),
    ("software",),
    ("station_version",),
    ("provenance", "session_file"),
    ("provenance", "session_sha256"),  # checked first, on its own line
    ("calibration", "file"),
    ("calibration", "file_sha256"),
}
LIST_KEYS = ("name", "joint", "row")


@dataclass
class Verification:
    """The outcome: `differences` empty means the certificate matches the session."""

    certificate_id: str
    differences: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    figures_compared: int = 0

    @property
    def ok(self) -> bool:
        return not self.differences


def _show(value: Any) -> str:
    text = json.dumps(value, ensure_ascii=False)
    return text if len(text) <= 90 else text[:87] + "..."


def _scalar(value: Any) -> bool:
    return value is None or isinstance(value, str | int | float | bool)


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, bool) or isinstance(b, bool):
        return type(a) is type(b) and a == b
    return a == b


def _key(item: Any, index: int) -> str:
    if isinstance(item, dict):
        for key in LIST_KEYS:
            if key in item:
                return f"[{item[key]}]"
    return f"[{index}]"


def compare(stored: Any, rebuilt: Any, path: tuple[str, ...] = ()) -> list[str]:
    """One line per difference between a certificate and the one rebuilt from the session.

    A list of plain values (per-pose residuals, a position) that differs is one line saying
    how many entries differ and the first of them.
    """
    if path in NOT_COMPARED:
        return []
    where = ".".join(path).replace(".[", "[") or "certificate"
    if isinstance(stored, dict) and isinstance(rebuilt, dict):
        out = []
        for key in list(stored) + [k for k in rebuilt if k not in stored]:
            if (*path, key) in NOT_COMPARED:
                continue
            if key not in rebuilt:
                out.append(f"{where}.{key}: in the certificate, not in the recomputation")
            elif key not in stored:
                out.append(f"{where}.{key}: missing from the certificate")
            else:
                out.extend(compare(stored[key], rebuilt[key], (*path, key)))
        return out
    if isinstance(stored, list) and isinstance(rebuilt, list):
        if all(map(_scalar, stored)) and all(map(_scalar, rebuilt)):
            if len(stored) != len(rebuilt):
                return [f"{where}: certificate has {len(stored)} values, session gives "
                        f"{len(rebuilt)}"]
            bad = [i for i, (a, b) in enumerate(zip(stored, rebuilt, strict=True))
                   if not _same(a, b)]
            if not bad:
                return []
            i = bad[0]
            if len(stored) == 1:
                return [f"{where}: certificate {_show(stored)}, session gives {_show(rebuilt)}"]
            return [f"{where}: {len(bad)} of {len(stored)} values differ (first [{i}]: "
                    f"certificate {_show(stored[i])}, session gives {_show(rebuilt[i])})"]
        if len(stored) != len(rebuilt):
            return [f"{where}: certificate lists {len(stored)} entries, session gives "
                    f"{len(rebuilt)}"]
        out = []
        for i, (a, b) in enumerate(zip(stored, rebuilt, strict=True)):
            out.extend(compare(a, b, (*path, _key(a, i))))
        return out
    if _same(stored, rebuilt):
        return []
    return [f"{where}: certificate {_show(stored)}, session gives {_show(rebuilt)}"]


def count_figures(doc: Any) -> int:
    """How many numbers a certificate holds (reported by verify)."""
    if isinstance(doc, dict):
        return sum(count_figures(v) for v in doc.values())
    if isinstance(doc, list):
        return sum(count_figures(v) for v in doc)
    return int(isinstance(doc, int | float) and not isinstance(doc, bool))


def _is_station_session(path: Path) -> bool:
    """Whether `path` is at least an HDF5 file marked as a station session (read_session
    having refused it: then it is a session that fails its own checks, not a foreign file)."""
    try:
        with open_h5(path) as opened:
            f = getattr(opened, "file", opened)  # open_h5 yields an Opened holding the file
            value = f.attrs.get("format")
    except Exception:  # noqa: BLE001 - any refusal means "not a readable session"
        return False
    if isinstance(value, bytes):
        value = value.decode("utf-8", "replace")
    return value == "station-session"


def _as_issued_before_content_ids(cert: dict[str, Any], rebuilt: dict[str, Any],
                                  settings: Any, result: Verification) -> None:
    """A certificate from before issue 24: the rebuilt one gets its id rule and keeps its
    calibration digest (a digest of the run time too), with a note."""
    rebuilt.pop("certificate_id_rule", None)
    rebuilt["certificate_id"] = legacy_certificate_id(
        rebuilt["provenance"]["session_sha256"], settings, rebuilt["date"],
        rebuilt["acceptance"]["threshold_mm"])
    rebuilt["calibration"].pop("digest_version", None)
    rebuilt["calibration"]["digest"] = cert["calibration"]["digest"]
    result.notes.append("issued before content digests: its calibration digest covers the "
                        "fit's run time and was not compared")


def _check_files(cert: dict[str, Any], cert_path: Path, session_path: Path,
                 result: Verification) -> str:
    """The certificate's own digest, the PDF beside it and the session file's hash and
    name, into `result`; the session's SHA-256."""
    if content_digest(cert) != cert["digest_sha256"]:
        result.differences.append(
            "digest_sha256: the certificate's content does not match its digest "
            "(certificate.json was edited after issue)"
        )
    pdf = cert_path.with_name("certificate.pdf")
    if pdf.is_file():
        actual_pdf = sha256_file(pdf)
        if actual_pdf != cert["pdf_sha256"]:
            result.differences.append(
                f"pdf_sha256: {pdf.name} has SHA-256 {actual_pdf}, the certificate says "
                f"{cert['pdf_sha256']} (not the PDF issued with this certificate)"
            )
    else:
        result.notes.append(f"{pdf}: not found, the PDF was not checked")
    sha = sha256_file(session_path)  # StationError: missing or unreadable -> exit 2
    if sha != cert["provenance"]["session_sha256"]:
        result.differences.append(
            f"provenance.session_sha256: certificate {cert['provenance']['session_sha256']}, "
            f"session file has {sha}"
        )
    if session_path.name != cert["provenance"]["session_file"]:
        result.notes.append(
            f"the session file is named {session_path.name}, the certificate says "
            f"{cert['provenance']['session_file']}"
        )
    return sha


def verify_certificate(
    cert_path: str | Path, session_path: str | Path, validation_session: str | Path | None = None
) -> Verification:
    """Compare a certificate.json with the session it certifies (see the module docstring).
    validation_session: the certificate's validation session, whose section is recomputed
    (station.certificate.validation) and compared too; None: taken as recorded.

    Raises StationError (exit 2) for a malformed certificate, or a session file that is
    missing, unreadable or not a station session at all; a session that is a station
    session but fails its own checksums is a difference (it was changed after issue).
    """
    cert_path, session_path = Path(cert_path), Path(session_path)
    cert = read_certificate(cert_path)
    result = Verification(cert["certificate_id"])
    sha = _check_files(cert, cert_path, session_path, result)
    try:
        session = read_session(session_path)
    except StationError as exc:
        if not _is_station_session(session_path):
            raise
        result.differences.append(f"session: {exc}")
        return result
    settings = settings_from_json(cert["method"]["settings"])
    try:
        data = replace(session.pose_data(), source_sha256=sha)
        calibration = calibrate(data, settings)
        stamp_identity(calibration, session, sha)
        validation = cert.get("validation")
        if validation_session is not None:
            validation = validation_section(validation_session, calibration)
        rebuilt = build_certificate(
            session,
            SessionFile(session_path.name, sha, int(session_path.stat().st_size)),
            calibration,
            settings,
            cert["acceptance"]["threshold_mm"],
            parse_issued(cert["issued_utc"]),
            validation=validation,
            operator_added=cert["identity"]["operator"]
            if cert["identity"].get("operator_added_at_certification") else "",
        )
    except StationError as exc:
        result.differences.append(f"identification from the session failed: {exc}")
        return result
    if cert.get("validation") is not None and validation_session is None:
        result.notes.append("the validation section was taken as recorded, not recomputed")
    if "certificate_id_rule" not in cert:
        _as_issued_before_content_ids(cert, rebuilt, settings, result)
    result.differences.extend(compare(cert, rebuilt))
    result.figures_compared = count_figures(rebuilt)
    for key in sorted(set(cert["software"]) | set(rebuilt["software"])):
        a, b = cert["software"].get(key), rebuilt["software"].get(key)
        if a != b:
            result.notes.append(f"software {key}: certificate made with {a}, verified with {b}")
    return result
