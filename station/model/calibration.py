"""A calibration: the identified parameter vector and its figures, and its JSON file.

The JSON (`station identify --out CAL.json`) holds method, model, n_poses, metrics
{before, after, cv} each {rmse_mm, mean_abs_mm, max_mm}, parameters [{name, nominal,
deviation, sigma, unit, identified, reason, prior_sigma, posterior_sigma, determined}]
(sigma = posterior_sigma; chosen_prior_sigma: prior_sigma times the data-chosen prior
scale; determined "data" | "partly" | "prior" against it, see
`station.identify.prior`), prior {kind, length_sigma_mm, length_sigma_source, ...},
anchor_mm, outliers, condition_number, elapsed_s, plus `values` (the full internal
parameter vector, for exact reuse), `base_values` (the nominal kinematics with the
fitted anchor and cable zero: "before"), `envelope` (the joint-space region of the poses
it was identified on, `station.model.envelope.Envelope.to_json`), `sigma_values`,
`prior_sigma_values` and `chosen_prior_sigma_values` (the same vectors in internal units,
so a file reads back exactly), and its identity: `source_sha256` (the SHA-256 of the data
file it was identified from), `robot_serial`, `controller`, `digest_version` and `digest`
(station.model.digest: the digest covers all of it but `elapsed_s`, `station_version` and
`provenance` {host, identified_utc, source_file}, which say when, where and how long, not
what). With term families (`station.model.terms`) `values` and `parameters` carry their
parameters after the 31 geometric ones and `terms` names the families and their inputs;
`prior.scale` holds the prior's data-chosen scale and `adequacy` the comparison of the
residual with the noise.
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from station import __version__
from station.errors import StationError
from station.inputs.files import MAX_JSON_BYTES, read_small_text
from station.model.calibration_doc import check_calibration_doc
from station.model.calibration_report import CalibrationReport, JsonDoc
from station.model.correction import RBFCorrection, correction_from_json
from station.model.data import PoseData
from station.model.digest import DIGEST_VERSION, check_digest, with_digest
from station.model.discrepancy import Discrepancy, discrepancy_from_json
from station.model.envelope import Envelope
from station.model.held import Held, HoldCause
from station.model.measurement import CableModel
from station.model.parameters import ANCHOR, N_PARAMETERS, ParameterLayout
from station.model.terms.model import cable_model
from station.model.terms.termset import TermSet
from station.robots import load_robot

FORMAT = "station-calibration"
VERSION = 1


@dataclass
class Calibration:
    """Everything `station identify` found. Parameter vectors are full (31,), internal units."""

    method: str
    model: str
    robot: str
    n_poses: int
    values: np.ndarray
    base_values: np.ndarray
    sigma: np.ndarray  # NaN where not identified
    identified: np.ndarray  # bool (31,)
    held: dict[int, Held]  # why a parameter was held at nominal (station.model.held)
    metrics: dict[str, dict[str, float] | None]
    residuals_before_mm: np.ndarray
    residuals_after_mm: np.ndarray
    cv_residuals_mm: np.ndarray | None
    outliers: list[int]
    condition_number: float
    elapsed_s: float
    history: list[float] = field(default_factory=list)
    status: str = ""
    message: str = ""
    correction: RBFCorrection | None = None  # optional non-parametric compensation (rbf)
    discrepancy: Discrepancy | None = None  # what the physical model cannot explain (a GP)
    envelope: Envelope | None = None  # where the calibration was identified (joint space)
    prior_sigma: np.ndarray | None = None  # (31,) tolerance 1-sigma, internal units
    chosen_prior_sigma: np.ndarray | None = None  # the same with the data-chosen prior scale
    determined: list[str] | None = None  # per parameter: "data", "partly" or "prior"
    report: CalibrationReport = field(default_factory=CalibrationReport)  # beside the parameters
    robot_serial: str = ""  # identity of the robot measured ("" = not recorded)
    controller: str = ""
    source_sha256: str = ""  # SHA-256 of the data file it was identified from ("" = unknown)
    provenance: dict[str, str] = field(default_factory=dict)  # host, time, file: not digested
    digest: str = ""  # as read from CAL.json (station.model.digest); to_json() computes it afresh
    digest_warning: str = ""  # read_calibration's one-line warning ("" = the digest checked)
    terms: TermSet | None = None  # the term families, or None

    @property
    def names(self) -> list[str]:
        """Every parameter's name: the 31 geometric ones, then the terms'."""
        return [*self.layout.names, *([] if self.terms is None else self.terms.names)]

    @property
    def units(self) -> list[str]:
        return [*self.layout.units, *([] if self.terms is None else self.terms.units)]

    @property
    def display_scale(self) -> np.ndarray:
        """Internal -> display units of every parameter (rad -> deg, rad/Nm -> urad/Nm, ...)."""
        extra = np.zeros(0) if self.terms is None else self.terms.display_scale
        return np.r_[self.layout.display_scale, extra]

    def cable_model(self, data: PoseData) -> CableModel:
        """This calibration's cable model on `data` (with its term families)."""
        return cable_model(self.layout, data, self.model, self.terms)  # type: ignore[arg-type]

    @property
    def content_digest(self) -> str:
        """The digest of this calibration's content as `to_json` writes it."""
        return self.to_json()["digest"]

    @property
    def digests(self) -> tuple[str, ...]:
        """The digests this calibration goes by: its content's, then the one its file
        stored when that is another (a file from before issue 24)."""
        content = self.content_digest
        return (content,) if self.digest in ("", content) else (content, self.digest)

    @property
    def layout(self) -> ParameterLayout:
        return ParameterLayout.for_robot(load_robot(self.robot))

    def predict_mm(self, data: PoseData, calibrated: bool = True) -> np.ndarray:
        """Cable lengths this calibration predicts for new poses (no refitting)."""
        model = self.cable_model(data)
        if not calibrated:
            return model.predict(self.base_values)
        predicted = model.predict(self.values)
        if self.correction is not None:
            predicted = predicted + self.correction.predict_mm(data.joints_deg)
        if self.discrepancy is not None:  # inside the envelope only (model.discrepancy)
            inside = (np.ones(data.n_poses, bool) if self.envelope is None
                      else self.envelope.contains(data.joints_deg))
            predicted = predicted.copy()
            predicted[inside] += self.discrepancy.predict_mm(data.joints_deg[inside])
        return predicted

    def to_json(self) -> JsonDoc:
        layout = self.layout
        scale = self.display_scale
        units = self.units
        parameters = []
        for k, name in enumerate(self.names):
            kinematic = k < 24 or k >= N_PARAMETERS  # deviations from nominal (terms: from 0)
            nominal = (layout.nominal_dh[k] if k < 24 else 0.0) if kinematic \
                else self.base_values[k]
            deviation = self.values[k] if kinematic else self.values[k] - self.base_values[k]
            sigma = _display(self.sigma[k], scale[k])
            parameters.append(
                {
                    "name": name,
                    "nominal": float(nominal * scale[k]),
                    "deviation": float(deviation * scale[k]),
                    "sigma": sigma,
                    "unit": units[k],
                    "identified": bool(self.identified[k]),
                    "reason": self.held[k].reason if k in self.held else "",
                    "prior_sigma": None
                    if self.prior_sigma is None
                    else _display(self.prior_sigma[k], scale[k]),
                    "posterior_sigma": sigma,
                    "chosen_prior_sigma": None if self.chosen_prior_sigma is None
                    else _display(self.chosen_prior_sigma[k], scale[k]),
                    "determined": None if self.determined is None else self.determined[k],
                }
            )
        doc = {
            "format": FORMAT,
            "version": VERSION,
            "station_version": __version__,
            "digest_version": DIGEST_VERSION,
            "source_sha256": self.source_sha256,
            "robot_serial": self.robot_serial,
            "controller": self.controller,
            "method": self.method,
            "model": self.model,
            "robot": self.robot,
            "n_poses": self.n_poses,
            "metrics": self.metrics,
            "parameters": parameters,
            "anchor_mm": [float(v) for v in self.values[ANCHOR]],
            "outliers": [int(i) for i in self.outliers],
            "condition_number": float(self.condition_number),
            "elapsed_s": float(self.elapsed_s),
            "status": self.status,
            "message": self.message,
            "history_rmse_mm": [float(v) for v in self.history],
            "residuals_mm": {
                "before": [float(v) for v in self.residuals_before_mm],
                "after": [float(v) for v in self.residuals_after_mm],
                "cv": None
                if self.cv_residuals_mm is None
                else [float(v) for v in self.cv_residuals_mm],
            },
            "values": [float(v) for v in self.values],
            "base_values": [float(v) for v in self.base_values],
            "sigma_values": _internal(self.sigma),
            "prior_sigma_values": None if self.prior_sigma is None else _internal(self.prior_sigma),
            "chosen_prior_sigma_values": None if self.chosen_prior_sigma is None
            else _internal(self.chosen_prior_sigma),
            "provenance": dict(self.provenance),
            "correction": None if self.correction is None else self.correction.to_json(),
            "envelope": None if self.envelope is None else self.envelope.to_json(),
            **self.report.to_json(),
        }
        if self.discrepancy is not None:  # absent, not null: earlier files stay byte-equal
            doc["discrepancy"] = self.discrepancy.to_json()
        return with_digest(doc)

    def determined_counts(self) -> dict[str, int]:
        """How many parameters the data, partly, or only the prior determined."""
        kinds = self.determined or []
        return {kind: kinds.count(kind) for kind in ("data", "partly", "prior")}

    def write(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_json(), indent=2) + "\n", encoding="utf-8")


def read_calibration(path: str | Path) -> Calibration:
    """Load a calibration JSON written by `station identify`; StationError if it is not one."""
    path = Path(path)
    text = read_small_text(path, "a calibration JSON file", MAX_JSON_BYTES)
    try:
        doc = json.loads(text)
    except (json.JSONDecodeError, RecursionError) as exc:
        raise StationError(f"{path}: not a calibration JSON file ({exc})") from None
    if not isinstance(doc, dict) or doc.get("format") != FORMAT:
        raise StationError(f"{path}: not a station calibration file (format != {FORMAT!r})")
    if doc.get("version") != VERSION:
        raise StationError(f"{path}: calibration version {doc.get('version')!r} is not supported")
    terms = _read_terms(path, doc)
    check_calibration_doc(doc, str(path), 0 if terms is None else terms.n_parameters)
    identity = check_digest(doc, str(path))  # exit 2 when edited; a warning when missing
    try:
        params = doc["parameters"]
        scale = np.r_[ParameterLayout.for_robot(load_robot(doc.get("robot", "irb120"))
                                                ).display_scale,
                      np.zeros(0) if terms is None else terms.display_scale]
        residuals = doc.get("residuals_mm") or {}
        correction = None
        if doc.get("correction"):
            correction = correction_from_json(doc["correction"])
        discrepancy = None
        if doc.get("discrepancy"):
            discrepancy = discrepancy_from_json(doc["discrepancy"])
        return Calibration(
            method=doc["method"],
            model=doc["model"],
            robot=doc.get("robot", "irb120"),
            n_poses=int(doc["n_poses"]),
            values=np.array(doc["values"], float),
            base_values=np.array(doc["base_values"], float),
            sigma=_read_sigma(doc, scale),
            identified=np.array([p["identified"] for p in params], bool),
            held={k: Held(HoldCause.RECORDED, text=p["reason"])
                  for k, p in enumerate(params) if p.get("reason")},
            metrics=doc["metrics"],
            residuals_before_mm=np.array(residuals.get("before", []), float),
            residuals_after_mm=np.array(residuals.get("after", []), float),
            cv_residuals_mm=None
            if residuals.get("cv") is None
            else np.array(residuals["cv"], float),
            outliers=list(doc.get("outliers", [])),
            condition_number=float(doc["condition_number"]),
            elapsed_s=float(doc["elapsed_s"]),
            history=list(doc.get("history_rmse_mm", [])),
            status=doc.get("status", ""),
            message=doc.get("message", ""),
            correction=correction,
            discrepancy=discrepancy,
            envelope=_read_envelope(path, doc.get("envelope")),
            prior_sigma=_read_prior_sigma(doc, scale),
            chosen_prior_sigma=_read_prior_sigma(doc, scale, "chosen_prior_sigma"),
            determined=[p["determined"] for p in params]
            if all(p.get("determined") for p in params)
            else None,
            report=CalibrationReport.from_json(doc),
            robot_serial=str(doc.get("robot_serial") or ""),
            controller=str(doc.get("controller") or ""),
            source_sha256=str(doc.get("source_sha256") or ""),
            provenance=dict(doc.get("provenance") or {}),
            digest=identity.digest,
            digest_warning=identity.warning,
            terms=terms,
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise StationError(f"{path}: calibration file is incomplete or malformed ({exc})") from None


def _display(value: float, scale: float) -> float | None:
    return None if not np.isfinite(value) else float(value * scale)


def _internal(vector: np.ndarray) -> list[float | None]:
    """A parameter vector in internal units as JSON (NaN, not identified: null)."""
    return [float(v) if np.isfinite(v) else None for v in vector]


def _vector_back(values: list[float | None]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], float)


def _read_sigma(doc: JsonDoc, scale: np.ndarray) -> np.ndarray:
    """The posterior sigma in internal units: `sigma_values` as written, or (files from
    before issue 24) the parameters' display sigma scaled back."""
    if doc.get("sigma_values") is not None:
        return _vector_back(doc["sigma_values"])
    return _vector_back([p["sigma"] for p in doc["parameters"]]) / scale


def _read_prior_sigma(doc: JsonDoc, scale: np.ndarray, key: str = "prior_sigma"
                      ) -> np.ndarray | None:
    """A prior sigma vector in internal units: `<key>_values` as written, or (older files)
    the parameters' display values scaled back; None when the file has none."""
    if doc.get(f"{key}_values") is not None:
        return _vector_back(doc[f"{key}_values"])
    params = doc["parameters"]
    if not all(p.get(key) is not None for p in params):
        return None
    return np.array([p[key] for p in params], float) / scale


def _read_terms(path: Path, doc: JsonDoc) -> TermSet | None:
    """The calibration's TermSet (None: no term families, or a file from before them)."""
    record = doc.get("terms")
    if not isinstance(record, dict) or not record.get("families"):
        return None
    return TermSet.from_json(record, load_robot(doc.get("robot", "irb120")), str(path))


def _read_envelope(path: Path, record: object) -> Envelope | None:
    """The envelope of a calibration file (None in files written before it existed)."""
    if not record:
        return None
    try:
        return Envelope.from_json(record)
    except StationError as exc:
        raise StationError(f"{path}: {exc}") from None
