"""Acceptance: `station run --sim` plans, collects 120 poses, identifies both models and
predicts 300 fresh poses of the same virtual cell within 0.04 mm RMS of their TRUE lengths
(noise 0.02 mm, joint readout 0.01 deg)."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from station.model.digest import sha256_file
from station.session import read_session
from tests.conftest import ROOT

pytestmark = pytest.mark.system

POSITION_3D_MM = {"joints": 0.06, "cartesian": 0.04}  # issue 11 acceptance, default prior


def test_run_sim_calibrates_the_virtual_cell_to_its_truth(tmp_path):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "station.cli", "run", "--sim", "--seed", "11",
         "--time-scale", "0.01", "--validate", "3", "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=240,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]
    summary = json.loads((out / "run-summary.json").read_text())
    assert summary["collect"]["accepted"] == 120
    assert summary["collect"]["skipped"] == 0
    assert summary["plan"]["condition_number"] < summary["plan"]["random_condition_number"]
    truth = summary["truth_check"]
    assert truth["n_poses"] == 300
    for model in ("joints", "cartesian"):
        calibrated = truth[model]["calibrated"]["rmse_mm"]
        nominal = truth[model]["nominal"]["rmse_mm"]
        assert calibrated <= 0.04, (model, calibrated)
        assert nominal > 10 * calibrated
        # issue 11: the aligned 3D hook error on the reachable workspace, not only lengths
        position = truth[model]["position_3d_mm"]
        assert set(position) == {"nominal", "calibrated"}
        assert position["calibrated"]["rmse_mm"] <= POSITION_3D_MM[model], (model, position)
        assert position["nominal"]["rmse_mm"] > 10 * position["calibrated"]["rmse_mm"]
        cal = json.loads((out / f"calibration-{model}.json").read_text())
        assert cal["method"] == "ukf-slm" and cal["model"] == model and cal["n_poses"] == 120
    assert "truth check on 300 fresh poses" in proc.stdout
    assert (out / "plan.csv").is_file() and (out / "session.h5").is_file()
    # the truth never reaches the session
    session_bytes = (out / "session.h5").read_bytes()
    assert b"truth" not in session_bytes
    # --validate 3: the cartesian calibration applied on 3 fresh poses (station validate)
    validation = json.loads((out / "validation.json").read_text())
    for key in ("uncompensated", "compensated", "truth_3d_mm", "n_poses", "calibration_digest",
                "session_path", "session_sha256"):
        assert key in validation
    assert validation["n_poses"] == 3
    assert validation["session_path"] == str(out / "validation.h5")
    assert validation["session_sha256"] == sha256_file(out / "validation.h5")
    assert validation["calibration_digest"] == json.loads(
        (out / "calibration-cartesian.json").read_text())["digest"]
    compensated, uncompensated = validation["compensated"], validation["uncompensated"]
    assert set(compensated) >= {"rmse_mm", "mean_abs_mm", "max_mm", "repeatability_mm"}
    assert compensated["rmse_mm"] < 0.05 and compensated["rmse_mm"] < uncompensated["rmse_mm"] / 5
    assert [r["visits"] for r in compensated["repeatability"]] == [5, 5, 5]
    assert 0 < compensated["repeatability_mm"] < 0.05
    truth_3d = validation["truth_3d_mm"]
    assert truth_3d["compensated"]["rmse_mm"] < truth_3d["uncompensated"]["rmse_mm"] / 5
    assert set(truth_3d["removed"]) >= {"rotation_about_axis1_deg", "shift_along_axis1_mm"}
    assert summary["validation"]["model"] == "cartesian"
    stored = read_session(out / "validation.h5")
    assert stored.config["purpose"] == "validation" and stored.n_poses == 2 * (3 + 15)
    # the compensated pass comes first, at the compensated joints
    first = np.array([p["compensated_deg"] for p in validation["poses"]])
    np.testing.assert_allclose(stored.poses.joints_deg[:3], first, atol=0.006)
    assert b"truth" not in (out / "validation.h5").read_bytes()
    # the certificate carries the validation section, and verify recomputes it from V.h5
    cert = json.loads((out / "certificate.json").read_text())
    section = cert["validation"]
    assert section["compensated"]["rmse_mm"] == validation["compensated"]["rmse_mm"]
    assert section["session_sha256"] == validation["session_sha256"]
    assert len(section["errors_mm"]["compensated"]) == 3
    # every measured rule holds (MAP parameters within 5 prior sigmas, CV RMSE, validation);
    # sim.toml names no operator, so the verdict is INCOMPLETE for that alone
    acc = cert["acceptance"]
    assert acc["failed"] == [] and acc["incomplete"] == ["identity"], acc
    assert acc["verdict"] == "INCOMPLETE"
    assert next(r for r in acc["rules"] if r["id"] == "identity")["detail"] == \
        "not recorded: operator"
    verify = subprocess.run(
        [sys.executable, "-m", "station.cli", "verify", str(out / "certificate.json"),
         str(out / "session.h5"), "--validation", str(out / "validation.h5")],
        cwd=ROOT, capture_output=True, text=True, timeout=240,
    )
    assert verify.returncode == 0, verify.stdout + verify.stderr
    assert "validation section was taken as recorded" not in verify.stderr
    assert_command_line_steps_make_the_runs_figures(out, tmp_path, seed=11)


def assert_command_line_steps_make_the_runs_figures(out, tmp_path, seed: int) -> None:
    """`station identify` and `station certify` on the run's session (with the run's seed,
    which is the CV folds' seed) make the run's calibration and certificate: the same
    settings, the session's geometry and [geometry] sigmas, the same figures (issue 14)."""
    from station.cli import main

    session = out / "session.h5"
    again = tmp_path / "identify-cartesian.json"
    assert main(["identify", str(session), "--model", "cartesian", "--seed", str(seed),
                 "--out", str(again)]) == 0
    ours = json.loads(again.read_text())
    runs = json.loads((out / "calibration-cartesian.json").read_text())
    for key in ("settings", "metrics", "parameters", "values", "residuals_mm", "prior"):
        assert ours[key] == runs[key], key
    assert main(["certify", str(session), "--seed", str(seed), "--validation",
                 str(out / "validation.h5"), "--out", str(tmp_path / "cert")]) == 1  # INCOMPLETE
    ours = json.loads((tmp_path / "cert" / "certificate.json").read_text())
    runs = json.loads((out / "certificate.json").read_text())
    for key in ("identity", "provenance", "method", "results", "acceptance", "uncertainty",
                "envelope", "robustness", "validation"):
        assert ours[key] == runs[key], key
