"""A calibration: the identified parameter vector and its figures, and its JSON file.

The JSON (`station identify --out CAL.json`) holds method, model, n_poses, metrics
{before, after, cv} each {rmse_mm, mean_abs_mm, max_mm}, parameters [{name, nominal,
deviation, sigma, unit, identified, reason, prior_sigma, posterior_sigma, determined}]
(sigma = posterior_sigma; determined "data" | "partly" | "prior", see
`station.identify.prior`), prior {kind, length_sigma_mm, length_sigma_source, ...},
anchor_mm, outliers, condition_number, elapsed_s, plus `values` (the full internal
parameter vector, for exact reuse), `base_values` (the nominal kinematics with the
fitted anchor and cable zero: "before"), `envelope` (the joint-space region of the poses
it was identified on, `station.model.envelope.Envelope.to_json`), `sigma_values` and
`prior_sigma_values` (the same vectors in internal units, so a file reads back exactly),
and its identity: `source_sha256` (the SHA-256 of the data file it was identified from),
`robot_serial`, `controller`, `digest_version` and `digest` (station.model.digest: the
digest covers all of it but `elapsed_s`, `station_version` and `provenance` {host,
identified_utc, source_file}, which say when, where and how long, not what).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from station import __version__
from station.errors import StationError
from station.inputs.files import MAX_JSON_BYTES, read_small_text
from station.model.calibration_doc import check_calibration_doc
from station.model.data import PoseData
from station.model.digest import DIGEST_VERSION, check_digest, with_digest
from station.model.envelope import Envelope
from station.model.held import Held, HoldCause
from station.model.measurement import CableModel
from station.model.parameters import ANCHOR, ParameterLayout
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
    correction: Any = None  # optional non-parametric compensation (rbf)
    envelope: Envelope | None = None  # where the calibration was identified (joint space)
    prior_sigma: np.ndarray | None = None  # (31,) tolerance 1-sigma, internal units
    determined: list[str] | None = None  # per parameter: "data", "partly" or "prior"
    extra: dict[str, Any] = field(default_factory=dict)
    robot_serial: str = ""  # identity of the robot measured ("" = not recorded)
    controller: str = ""
    source_sha256: str = ""  # SHA-256 of the data file it was identified from ("" = unknown)
    provenance: dict[str, Any] = field(default_factory=dict)  # host, time, file: not digested
    digest: str = ""  # as read from CAL.json (station.model.digest); to_json() computes it afresh
    digest_warning: str = ""  # read_calibration's one-line warning ("" = the digest checked)

    @property
    def content_digest(self) -> str:
        """The digest of this calibration's content as `to_json` writes it."""
        return self.to_json()["digest"]

    @property
    def names(self) -> tuple[str, ...]:
        """The digests this calibration goes by: its content's, then the one its file
        stored when that is another (a file from before issue 24)."""
        content = self.content_digest
        return (content,) if self.digest in ("", content) else (content, self.digest)

    @property
    def layout(self) -> ParameterLayout:
        return ParameterLayout.for_robot(load_robot(self.robot))

    def predict_mm(self, data: PoseData, calibrated: bool = True) -> np.ndarray:
        """Cable lengths this calibration predicts for new poses (no refitting)."""
        model = CableModel(self.layout, data, self.model)  # type: ignore[arg-type]
        if not calibrated:
            return model.predict(self.base_values)
        predicted = model.predict(self.values)
        if self.correction is not None:
            predicted = predicted + self.correction.predict_mm(data.joints_deg)
        return predicted

    def to_json(self) -> dict[str, Any]:
        layout = self.layout
        scale = layout.display_scale
        parameters = []
        for k, name in enumerate(layout.names):
            kinematic = k < 24
            nominal = layout.nominal_dh[k] if kinematic else self.base_values[k]
            deviation = self.values[k] if kinematic else self.values[k] - self.base_values[k]
            sigma = _display(self.sigma[k], scale[k])
            parameters.append(
                {
                    "name": name,
                    "nominal": float(nominal * scale[k]),
                    "deviation": float(deviation * scale[k]),
                    "sigma": sigma,
                    "unit": layout.units[k],
                    "identified": bool(self.identified[k]),
                    "reason": self.held[k].reason if k in self.held else "",
                    "prior_sigma": None
                    if self.prior_sigma is None
                    else _display(self.prior_sigma[k], scale[k]),
                    "posterior_sigma": sigma,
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
            "provenance": dict(self.provenance),
            "correction": None if self.correction is None else self.correction.to_json(),
            "envelope": None if self.envelope is None else self.envelope.to_json(),
            **self.extra,
        }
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
    check_calibration_doc(doc, str(path))
    identity = check_digest(doc, str(path))  # exit 2 when edited; a warning when missing
    try:
        params = doc["parameters"]
        residuals = doc.get("residuals_mm") or {}
        correction = None
        if doc.get("correction"):
            from station.model.correction import correction_from_json

            correction = correction_from_json(doc["correction"])
        return Calibration(
            method=doc["method"],
            model=doc["model"],
            robot=doc.get("robot", "irb120"),
            n_poses=int(doc["n_poses"]),
            values=np.array(doc["values"], float),
            base_values=np.array(doc["base_values"], float),
            sigma=_read_sigma(doc),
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
            envelope=_read_envelope(path, doc.get("envelope")),
            prior_sigma=_read_prior_sigma(doc),
            determined=[p["determined"] for p in params]
            if all(p.get("determined") for p in params)
            else None,
            extra={key: doc[key] for key in ("settings", "prior", "outlier_share", "outliers_kept",
                                             "outlier_blocks", "robust", "warnings", "drift")
                   if key in doc},
            robot_serial=str(doc.get("robot_serial") or ""),
            controller=str(doc.get("controller") or ""),
            source_sha256=str(doc.get("source_sha256") or ""),
            provenance=dict(doc.get("provenance") or {}),
            digest=identity.digest,
            digest_warning=identity.warning,
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise StationError(f"{path}: calibration file is incomplete or malformed ({exc})") from None


def _display(value: float, scale: float) -> float | None:
    return None if not np.isfinite(value) else float(value * scale)


def _internal(vector: np.ndarray) -> list[float | None]:
    """A parameter vector in internal units as JSON (NaN, not identified: null)."""
    return [float(v) if np.isfinite(v) else None for v in vector]


def _vector_back(values: list[Any]) -> np.ndarray:
    return np.array([np.nan if v is None else v for v in values], float)


def _read_sigma(doc: dict[str, Any]) -> np.ndarray:
    """The posterior sigma in internal units: `sigma_values` as written, or (files from
    before issue 24) the parameters' display sigma scaled back."""
    if doc.get("sigma_values") is not None:
        return _vector_back(doc["sigma_values"])
    params = doc["parameters"]
    scale = ParameterLayout.for_robot(load_robot(doc.get("robot", "irb120"))).display_scale
    return _vector_back([p["sigma"] for p in params]) / scale


def _read_prior_sigma(doc: dict[str, Any]) -> np.ndarray | None:
    if doc.get("prior_sigma_values") is not None:
        return _vector_back(doc["prior_sigma_values"])
    params = doc["parameters"]
    if not all(p.get("prior_sigma") is not None for p in params):
        return None
    scale = ParameterLayout.for_robot(load_robot(doc.get("robot", "irb120"))).display_scale
    return np.array([p["prior_sigma"] for p in params], float) / scale


def _read_envelope(path: Path, record: Any) -> Envelope | None:
    """The envelope of a calibration file (None in files written before it existed)."""
    if not record:
        return None
    try:
        return Envelope.from_json(record)
    except StationError as exc:
        raise StationError(f"{path}: {exc}") from None
