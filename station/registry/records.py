"""What the registry keeps of a certificate or a drift check: one entry and its files."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from station import __version__
from station.model.digest import sha256_file
from station.registry.store import now_utc


def file_row(name: str, path: Path) -> dict[str, Any]:
    path = Path(path).resolve()
    return {"name": name, "path": str(path), "sha256": sha256_file(path),
            "size_bytes": int(path.stat().st_size)}


def certificate_record(cert: dict[str, Any], json_path: Path, pdf_path: Path,
                       calibration_path: Path, session_path: Path
                       ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The entry of an issued certificate and its four files."""
    acc, res = cert["acceptance"], cert["results"]
    settings = cert["method"]["settings"]
    metrics = res["metrics"]
    entry = {
        "kind": "certificate",
        "recorded_utc": now_utc(),
        "measured_utc": cert["provenance"]["time_span"]["start_utc"],
        "robot_serial": cert["identity"]["robot"]["serial"],
        "controller": cert["identity"]["robot"]["controller"],
        "method": settings["method"],
        "model": settings["model"],
        "verdict": acc["verdict"],
        "rmse_mm": metrics["cv"]["rmse_mm"],
        "max_mm": metrics["cv"]["max_mm"],
        "threshold_mm": acc["threshold_mm"],
        "certificate_id": cert["certificate_id"],
        "calibration_digest": cert["calibration"]["digest"],
        "station_version": __version__,
        "detail": {
            "metrics": metrics,
            "failed": acc["failed"],
            "incomplete": acc["incomplete"],
            "n_poses": cert["provenance"]["n_poses"],
            "session_sha256": cert["provenance"]["session_sha256"],
            "expanded_uncertainty_mm": cert["uncertainty"]["cv_rmse"]["expanded_mm"],
        },
    }
    files = [file_row("certificate.json", json_path), file_row("certificate.pdf", pdf_path),
             file_row("calibration.json", calibration_path), file_row("session", session_path)]
    return entry, files


def check_record(doc: dict[str, Any], calibration: Any, check_path: Path, session_path: Path
                 ) -> tuple[dict[str, Any], list[dict[str, Any]]]:
    """The entry of a drift check (station.check.compare) and its two files."""
    entry = {
        "kind": "check",
        "recorded_utc": now_utc(),
        "measured_utc": doc["measured_utc"],
        "robot_serial": doc["robot_serial"],
        "controller": calibration.controller,
        "method": calibration.method,
        "model": calibration.model,
        "verdict": doc["verdict"],
        "rmse_mm": doc["rmse_mm"],
        "max_mm": doc["max_mm"],
        "threshold_mm": doc["thresholds_mm"]["recalibrate"],
        "certificate_id": None,
        "calibration_digest": doc["calibration_digest"],
        "station_version": __version__,
        "detail": {"thresholds_mm": doc["thresholds_mm"], "n_poses": doc["n_poses"],
                   "mean_mm": doc["mean_mm"], "sim": doc["sim"]},
    }
    return entry, [file_row("check.json", check_path), file_row("session", session_path)]
