"""One small file of every kind the station writes, built once (tests of the kind rule).

Real formats throughout: the recorded calibration session, copies of it that store the
`purpose` a validation or a check session stores, a short flight written by the flying
format's own writer, a calibration identified from the recording, a certificate of it
(not recorded in any registry), the figures of a validation and of a check as their writers
lay them out (format and calibration digest), and a run folder.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import h5py
import numpy as np

from station.inputs.kinds import Kind
from station.session import schema
from tests.cli import ROOT

RECORDING = ROOT / "recordings" / "sim_irb120_seed0.h5"


def with_purpose(src: Path, dst: Path, purpose: str) -> Path:
    """A copy of session `src` whose stored configuration says `purpose` (as the
    validation and check runs write it), with the configuration's checksum renewed."""
    shutil.copyfile(src, dst)
    with h5py.File(dst, "r+") as f:
        text = f["config"][()]
        doc = json.loads(text.decode() if isinstance(text, bytes) else text)
        doc["purpose"] = purpose
        new = json.dumps(doc, sort_keys=True)
        del f["config"]
        ds = f.create_dataset("config", data=new, dtype=h5py.string_dtype("utf-8"))
        ds.attrs["crc32"] = np.uint32(schema.text_crc(new))
    return dst


def short_flight(path: Path) -> Path:
    """A complete two-second flight written by `StreamWriter` (the flying format)."""
    from station.config.cell import load_config
    from station.model.flight_timing import JointStream, Readings
    from station.session.streams import StreamWriter

    t = np.arange(0.0, 2.0, 0.004)
    q = np.tile(np.array([0.0, 10.0, 10.0, 0.0, 30.0, 0.0]), (t.size, 1)) + t[:, None]
    writer = StreamWriter.create(path, load_config(None).to_json(), {"waypoints": []})
    writer.append(JointStream(t, q, np.zeros((t.size, 3)) + 400.0),
                  Readings(t[::2] + 0.001, 800.0 + t[::2]))
    writer.close(True)
    return path


def build_kinds(folder: Path) -> dict[Kind, Path]:
    """A file (or folder) of every kind the station writes, in `folder`."""
    from station.certificate import write_certificate
    from station.run.identify import IdentifyRequest, identify_session

    cal = folder / "CAL.json"
    identified = identify_session(RECORDING, IdentifyRequest(
        method="lm", cv_folds=2, terms=()), out=cal)
    certified = folder / "certified"
    write_certificate(RECORDING, identified.calibration, certified,
                      settings=identified.settings, check_reproducible=False)
    digest = json.loads(cal.read_text())["digest"]
    v_json, check_json = folder / "V.json", folder / "CHECK.json"
    v_json.write_text(json.dumps({"format": "station-validation", "calibration_digest": digest}))
    check_json.write_text(json.dumps({"format": "station-check", "calibration_digest": digest}))
    run_folder = folder / "run"
    run_folder.mkdir()
    shutil.copyfile(RECORDING, run_folder / "session.h5")
    csv = folder / "poses.csv"
    shutil.copyfile(ROOT / "fixtures" / "robotcali" / "robotcali_test10.csv", csv)
    return {
        Kind.CALIBRATION_SESSION: RECORDING,
        Kind.VALIDATION_SESSION: with_purpose(RECORDING, folder / "V.h5", "validation"),
        Kind.CHECK_SESSION: with_purpose(RECORDING, folder / "CHECK.h5", "check"),
        Kind.FLIGHT: short_flight(folder / "flying.h5"),
        Kind.CALIBRATION: cal,
        Kind.CERTIFICATE: certified / "certificate.json",
        Kind.VALIDATION_FIGURES: v_json,
        Kind.CHECK_FIGURES: check_json,
        Kind.RUN_FOLDER: run_folder,
        Kind.CERTIFICATE_FOLDER: certified,
        Kind.CSV: csv,
    }
