"""`station run --sim --flying SECONDS` through the CLI: exit 1 (a flying run writes no
certificate, as certify's INCOMPLETE), the run-summary's collection and truth timing, the
CAL.json timing, and the identified clock offset and lag against the cell's truth.

The bounds are for a 15 s path (about 3000 readings): the offset within 4 of its own
sigmas and 1.5 ms of the truth, the lag within 20 % (issue 26 asks 0.5 ms and 20 % of a
60 s path). --terms none, --cv 0 and 50 truth poses keep the test short."""

from __future__ import annotations

import json

import numpy as np
import pytest

from station.cli import main

pytestmark = pytest.mark.system

OFFSET_BOUND_MS = 1.5
OFFSET_BOUND_SIGMAS = 4.0
LAG_BOUND = 0.2
TIMING_KEYS = {"offset_ms", "offset_sigma_ms", "lag_ms", "readings_used", "readings_dropped"}


def test_run_sim_flying_identifies_the_timing_and_writes_its_contract(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["run", "--sim", "--flying", "15", "--time-scale", "0.01", "--seed", "1",
                 "--terms", "none", "--cv", "0", "--truth-poses", "50", "--out", str(out)])
    text = capsys.readouterr()
    assert code == 1, text.err[-2000:]  # no certificate: as certify's INCOMPLETE
    summary = json.loads((out / "run-summary.json").read_text())
    collection = summary["collection"]
    assert collection["mode"] == "flying"
    path = np.loadtxt(out / "plan-flying.csv", delimiter=",", skiprows=1)
    assert collection["robot_time_s"] == pytest.approx(path[-1, 0], abs=1e-4)
    assert collection["path_s"] <= 15.0 + 1e-6
    assert collection["robot_time_s"] == pytest.approx(
        collection["path_s"] + collection["approach_s"])
    assert collection["path_check"]["ok"]
    cal = json.loads((out / "calibration-cartesian.json").read_text())
    timing = cal["timing"]
    assert set(timing) >= TIMING_KEYS
    assert timing == summary["timing"]
    assert timing["readings_used"] > 1000 and timing["readings_dropped"] >= 0
    truth = summary["truth"]["timing"]
    assert {"offset_ms", "lag_ms"} <= set(truth)
    error_ms = abs(timing["offset_ms"] - truth["offset_ms"])
    assert 0 < timing["offset_sigma_ms"] < OFFSET_BOUND_MS
    assert error_ms <= min(OFFSET_BOUND_MS, OFFSET_BOUND_SIGMAS * timing["offset_sigma_ms"]), (
        timing, truth)
    assert abs(timing["lag_ms"] - truth["lag_ms"]) <= LAG_BOUND * truth["lag_ms"], (timing, truth)
    # the truth never reaches the streams file
    assert b"truth" not in (out / "flying.h5").read_bytes()
    checked = summary["truth_check"]["cartesian"]["position_3d_mm"]
    # a 15 s path has 8 waypoints: it calibrates, but not to the 60 s path's accuracy
    # (measured with these options: seed 0 0.097 mm, seed 1 0.50 mm; nominal 1.5 mm)
    assert checked["calibrated"]["rmse_mm"] < checked["nominal"]["rmse_mm"] / 2


def test_run_sim_flying_with_a_bad_duration_is_one_line_and_exit_2(tmp_path, capsys):
    code = main(["run", "--sim", "--flying", "0", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 2 and "must be > 0" in err and len(err.strip().splitlines()) == 1, err
