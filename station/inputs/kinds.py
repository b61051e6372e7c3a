"""What a file the station wrote is: one detector for every command (docs/records.md).

The station writes these kinds: a calibration session (S.h5), a validation session
(V.h5) and a check session (CHECK.h5) (one HDF5 format, told apart by the `purpose` of
the configuration they store), a flight (flying.h5, format "station-flying"), a
calibration (CAL.json), a certificate (certificate.json), the figures of a validation
(V.json) or of a check (CHECK.json), and the folders `run` and `certify` write (a run
folder, a certificate folder). A pose CSV comes from elsewhere (RobotCali) or from `plan`.

`detect(path)` names the kind from the file's own marks (its format and purpose, never
its name). `USES` says which kinds each command's file argument takes; `USES[name].
require(path)` refuses any other kind before any work, with one line saying what the file
is and what to do with it (a file the station did not write, or a missing one, is left to
its reader, which names the problem).
"""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path

from station.errors import StationError

HDF5_MAGIC = b"\x89HDF\r\n\x1a\n"  # the signature every HDF5 file starts with
_SNIFF_BYTES = 64 << 20  # the JSON files the station writes stay below this


class Kind(StrEnum):
    """A kind of file or folder, by what a person would call it."""

    CALIBRATION_SESSION = "a calibration session"
    VALIDATION_SESSION = "a validation session"
    CHECK_SESSION = "a check session"
    FLIGHT = "a flight (a flying collection's raw streams)"
    CALIBRATION = "a calibration (CAL.json)"
    CERTIFICATE = "a certificate (certificate.json)"
    VALIDATION_FIGURES = "a validation's figures (V.json)"
    CHECK_FIGURES = "a check's figures (CHECK.json)"
    RUN_FOLDER = "a run folder (station run --out)"
    CERTIFICATE_FOLDER = "a certificate folder (station certify --out)"
    CSV = "a CSV file"
    OTHER_HDF5 = "an HDF5 file of another program"
    OTHER = "not a file the station writes"
    MISSING = "missing"


SESSIONS = frozenset({Kind.CALIBRATION_SESSION, Kind.VALIDATION_SESSION, Kind.CHECK_SESSION})
POSE_DATA = SESSIONS | {Kind.CSV}  # what holds poses (identify, evaluate, export read them)

# What to do with a file of each kind that a command cannot use.
ADVICE = {
    Kind.CALIBRATION_SESSION: "identify or certify it (station certify S.h5 --out DIR)",
    Kind.VALIDATION_SESSION: "it measured a calibration on fresh poses: give it to "
                             "station certify S.h5 --validation V.h5 with the session that "
                             "calibration was identified from",
    Kind.CHECK_SESSION: "it checked a calibration for drift: its figures are in the "
                        "CHECK.json beside it and in station history",
    Kind.FLIGHT: "identify it (station identify F.h5 --out CAL.json), then validate that "
                 "calibration (station validate --sim CAL.json --out V.json)",
    Kind.CALIBRATION: "give it to evaluate, compensate, validate or check --cal, or to "
                      "certify --cal with the session it was identified from",
    Kind.CERTIFICATE: "verify it with station verify certificate.json S.h5",
    Kind.VALIDATION_FIGURES: "the session it measured is the .h5 beside it",
    Kind.CHECK_FIGURES: "the session it measured is the .h5 beside it",
    Kind.RUN_FOLDER: "give its session (DIR/session.h5 or DIR/flying.h5) or its "
                     "calibration (DIR/calibration-cartesian.json)",
    Kind.CERTIFICATE_FOLDER: "give its certificate.json or calibration.json",
    Kind.CSV: "a pose CSV is read by identify, evaluate, import and collect --plan",
    Kind.OTHER_HDF5: "give a session the station wrote",
    Kind.OTHER: "give a file the station wrote",
    Kind.MISSING: "check the path",
}


def detect(path: str | Path) -> Kind:
    """The kind of `path`, from its content (module docstring)."""
    path = Path(path)
    if path.is_dir():
        return _folder_kind(path)
    if not path.exists():
        return Kind.MISSING
    if not path.is_file():
        return Kind.OTHER
    try:
        with path.open("rb") as handle:
            head = handle.read(8)
    except OSError:
        return Kind.OTHER
    if head.startswith(HDF5_MAGIC):
        return _hdf5_kind(path)
    if head.lstrip()[:1] == b"{":
        return _json_kind(path)
    if path.suffix.lower() == ".csv":
        return Kind.CSV
    return Kind.OTHER


def describe(path: str | Path, kind: Kind | None = None) -> str:
    """"PATH: this is KIND" (missing: "PATH: no such file")."""
    kind = detect(path) if kind is None else kind
    return f"{path}: no such file" if kind is Kind.MISSING else f"{path}: this is {kind}"


def _folder_kind(path: Path) -> Kind:
    names = {p.name for p in path.iterdir()} if _listable(path) else set()
    if names & {"session.h5", "flying.h5", "run-summary.json", "plan.csv", "plan-flying.csv"}:
        return Kind.RUN_FOLDER
    if "certificate.json" in names:
        return Kind.CERTIFICATE_FOLDER
    return Kind.OTHER


def _listable(path: Path) -> bool:
    try:
        next(iter(path.iterdir()), None)
        return True
    except OSError:
        return False


def _hdf5_kind(path: Path) -> Kind:
    import h5py  # only an HDF5 file is opened: a CSV's kind loads no HDF5 reader

    try:
        with h5py.File(path, "r") as f:
            fmt = f.attrs.get("format")
            fmt = fmt.decode() if isinstance(fmt, bytes) else fmt
            if fmt == "station-flying":
                return Kind.FLIGHT
            if fmt != "station-session":
                return Kind.OTHER_HDF5
            purpose = "calibration"
            if "config" in f:
                text = f["config"][()]
                text = text.decode("utf-8") if isinstance(text, bytes) else str(text)
                doc = json.loads(text)
                if isinstance(doc, dict):
                    purpose = str(doc.get("purpose") or "calibration")
    except (OSError, KeyError, ValueError, TypeError, RuntimeError):
        return Kind.CALIBRATION_SESSION  # a damaged session: its reader says what is wrong
    return session_purpose_kind(purpose)


def session_purpose_kind(purpose: str) -> Kind:
    """The session kind of a stored `purpose` ("calibration", "validation", "check")."""
    return {"validation": Kind.VALIDATION_SESSION,
            "check": Kind.CHECK_SESSION}.get(purpose, Kind.CALIBRATION_SESSION)


def _json_kind(path: Path) -> Kind:
    try:
        if path.stat().st_size > _SNIFF_BYTES:
            return Kind.OTHER
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError, RecursionError):
        return Kind.OTHER
    fmt = doc.get("format") if isinstance(doc, dict) else None
    return {"station-calibration": Kind.CALIBRATION, "station-certificate": Kind.CERTIFICATE,
            "station-validation": Kind.VALIDATION_FIGURES,
            "station-check": Kind.CHECK_FIGURES}.get(fmt, Kind.OTHER)


FLIGHT_NOT_CERTIFIED = ("a flight has no certificate: the certificate's rules (the "
                        "cross-validated RMSE over poses, each pose's spread, the session's "
                        "identity) are written for stop-and-go sessions; identify it "
                        "(station identify F.h5 --out CAL.json) and validate that calibration "
                        "(station validate --sim CAL.json --out V.json), or certify a "
                        "stop-and-go session")


FLYING_CALIBRATION_NOT_CURRENT = (
    "a flight's calibration has no certificate (station run --flying and collect --flying "
    "write none), so it cannot be a robot's current calibration: check the current one "
    "(leave out --cal), or certify a stop-and-go session and check that")


def is_flying_calibration(calibration: object) -> bool:
    """Whether a calibration was identified from a flight (it carries the flight's
    `timing`: clock offset and sensor lag)."""
    return bool((getattr(calibration, "extra", None) or {}).get("timing"))


class Use:
    """What one command's argument accepts; `advice` overrides ADVICE for some kinds."""

    def __init__(self, what: str, accepted: frozenset[Kind],
                 advice: dict[Kind, str] | None = None) -> None:
        self.what, self.accepted, self.advice = what, accepted, advice or {}

    def require(self, path: str | Path) -> Kind:
        """`require` for this use (the advice for its kind, this use's own first)."""
        kind = detect(path)
        if kind in self.accepted or kind in (Kind.MISSING, Kind.OTHER, Kind.OTHER_HDF5):
            return kind
        raise StationError(f"{describe(path, kind)}; {self.what}: "
                           f"{self.advice.get(kind, ADVICE[kind])}")


_CAL = frozenset({Kind.CALIBRATION})
_NOT_CERTIFIED = {Kind.FLIGHT: FLIGHT_NOT_CERTIFIED}

# Every command's file argument and the kinds it accepts (tests/system/cli/test_kinds.py
# runs each command with each other kind from this table).
USES: dict[str, Use] = {
    "info SESSION": Use("station info takes a session or a flight", SESSIONS | {Kind.FLIGHT}),
    "export SESSION": Use("station export takes a session", SESSIONS,
                  {Kind.FLIGHT: "a flight holds raw streams, not poses: identify it "
                                "(station identify F.h5 --out CAL.json)"}),
    "import CSV": Use("station import takes a RobotCali-layout CSV", frozenset({Kind.CSV})),
    "identify DATA": Use("station identify takes a calibration session, a flight or a pose CSV",
                    frozenset({Kind.CALIBRATION_SESSION, Kind.FLIGHT, Kind.CSV})),
    "certify SESSION": Use("station certify takes a calibration session",
                   frozenset({Kind.CALIBRATION_SESSION}), _NOT_CERTIFIED),
    "certify --validation": Use("certify --validation takes a validation session "
                                "(station validate)", frozenset({Kind.VALIDATION_SESSION})),
    "certify --cal": Use("certify --cal takes a calibration", _CAL),
    "verify CERTIFICATE": Use("station verify takes a certificate.json",
                              frozenset({Kind.CERTIFICATE})),
    "verify SESSION": Use("station verify takes the certified calibration session",
                          frozenset({Kind.CALIBRATION_SESSION}), _NOT_CERTIFIED),
    "verify --validation": Use("verify --validation takes a validation session",
                               frozenset({Kind.VALIDATION_SESSION})),
    "evaluate CALIBRATION": Use("station evaluate takes a calibration first", _CAL),
    "evaluate DATA": Use("station evaluate measures a calibration on a session or a pose CSV",
                         POSE_DATA,
                         {Kind.FLIGHT: "a flight holds raw streams, not poses: evaluate on "
                                       "a session (station validate makes one)"}),
    "validate CALIBRATION": Use("station validate takes a calibration", _CAL),
    "check --cal": Use("check --cal takes a calibration", _CAL),
    "compensate CALIBRATION": Use("station compensate takes a calibration", _CAL),
    "urdf CALIBRATION": Use("station urdf takes a calibration (or none: --robot KEY)", _CAL),
}


def require_kinds(*uses: tuple[str, str | Path | None]) -> None:
    """`USES[name].require(path)` for each (name, path) given (None: not given)."""
    for name, path in uses:
        if path is not None:
            USES[name].require(path)
