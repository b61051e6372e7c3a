"""`station validate`: bad input is refused before the robot moves. (A whole validation run
on the virtual cell's fakes, V.json's fields and the certificate's recomputation are in
tests/system/run/test_run_sim.py, `station run --validate`; the TUI's in test_tui_validate.py.)"""

from __future__ import annotations

import numpy as np

from station.cli import main
from station.config.cell import load_config
from station.model.envelope import Envelope
from station.plan.design import candidate_pool
from tests.cli import assert_clean_error, station
from tests.compensation import write_truth_calibration


def _envelope() -> Envelope:
    cell = load_config(None)
    return Envelope.from_joints(
        candidate_pool(cell.plan_settings(n=120, seed=3), 120, np.random.default_rng(3)))


def test_validation_refuses_bad_input_before_moving(tmp_path, capsys):
    cal = write_truth_calibration(tmp_path / "cal.json", seed=0, serial="virtual-9")
    out = tmp_path / "V.json"
    assert main(["validate", str(cal), "--sim", "--n", "4", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "robot serial 'virtual-9'" in err and "--other-robot" in err
    assert not out.exists() and not (tmp_path / "V.h5").exists()
    assert main(["validate", str(cal), "--n", "4", "--out", str(out)]) == 2
    assert "needs --sim or --config" in capsys.readouterr().err
    result = station("validate", cal, "--sim", "--n", "2", "--out", out)
    assert_clean_error(result, "at least 3 poses")
    out.write_text("{}")
    assert main(["validate", str(cal), "--sim", "--out", str(out), "--other-robot"]) == 2
    assert "already exists" in capsys.readouterr().err
