"""Acceptance of a large arm's virtual cell: `station run --sim --config
fixtures/cells/sim-irb6700.toml` plans, collects, identifies, validates and certifies an
IRB 6700 with sim-real's errors scaled to it; the calibration removes at least nine tenths
of the aligned 3D hook error, and the compensated validation's true 3D error as much."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tests.conftest import ROOT

pytestmark = pytest.mark.system


@pytest.mark.parametrize("key", ["irb6700"])
def test_run_sim_on_the_robots_cell_passes(tmp_path, key):
    out = tmp_path / "run"
    proc = subprocess.run(
        [sys.executable, "-m", "station.cli", "run", "--sim", "--config",
         str(ROOT / "fixtures" / "cells" / f"sim-{key}.toml"), "--time-scale", "0.01",
         "--validate", "10", "--operator", "test", "--registry", str(tmp_path / "reg.sqlite"),
         "--out", str(out)],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
    )
    assert proc.returncode == 0, proc.stderr[-3000:]  # a PASS certificate
    summary = json.loads((out / "run-summary.json").read_text())
    assert summary["collect"]["accepted"] == 120
    position = summary["truth_check"]["cartesian"]["position_3d_mm"]
    assert position["calibrated"]["rmse_mm"] <= position["nominal"]["rmse_mm"] / 10, position
    truth_3d = summary["validation"]["truth_3d_rmse_mm"]
    assert truth_3d["compensated"] <= truth_3d["uncompensated"] / 10, truth_3d
    cert = json.loads((out / "certificate.json").read_text())
    assert cert["acceptance"]["verdict"] == "PASS"
