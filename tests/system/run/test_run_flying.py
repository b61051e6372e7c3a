"""`station run --sim --flying SECONDS` through the CLI: exit 1 (a flying run writes no
certificate, as certify's INCOMPLETE), the run-summary's collection and truth timing, the
CAL.json timing, and the identified clock offset and lag against the cell's truth.

The flight goes through the drivers (the virtual cell in its own process) in real time,
whatever --time-scale says (it paces the validation). The bounds are for a 15 s path
(about 2000 readings on a busy machine): the offset within 4 of its own sigmas (plus the
pty's delivery of the requests, which the offset takes with it) and 1.5 ms of the truth,
the lag within 20 % (issue 26 asks 0.5 ms and 20 % of a 60 s path).
--terms none, --cv 0 and 50 truth poses keep the test short."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from station.cli import main

pytestmark = pytest.mark.system

OFFSET_BOUND_MS = 1.5
OFFSET_BOUND_SIGMAS = 4.0
LAG_BOUND = 0.2
LINE_DELAY_MS = 0.5  # the pty's delivery of each request, a delay the offset takes with it
ROBOT_TIME_MARGIN_S = 5.0  # the waypoints' handshakes over RWS, on a busy machine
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
    # flown in real time: the path's time, and the controller's answers at its waypoints
    assert path[-1, 0] <= collection["robot_time_s"] < path[-1, 0] + ROBOT_TIME_MARGIN_S
    assert collection["path_s"] <= 15.0 + 1e-6
    assert path[-1, 0] == pytest.approx(collection["path_s"] + collection["approach_s"],
                                        abs=1e-4)
    assert collection["path_check"]["ok"]
    cal = json.loads((out / "calibration-cartesian.json").read_text())
    timing = cal["timing"]
    assert set(timing) >= TIMING_KEYS
    assert timing == summary["timing"]
    assert timing["readings_used"] > 1000 and timing["readings_dropped"] >= 0
    assert timing["readings_late_samples"] >= 0
    truth = summary["truth"]["timing"]
    assert {"offset_ms", "lag_ms"} <= set(truth)
    error_ms = abs(timing["offset_ms"] - truth["offset_ms"])
    assert 0 < timing["offset_sigma_ms"] < OFFSET_BOUND_MS
    assert error_ms <= min(OFFSET_BOUND_MS, OFFSET_BOUND_SIGMAS * timing["offset_sigma_ms"]
                           + LINE_DELAY_MS), (timing, truth)
    assert abs(timing["lag_ms"] - truth["lag_ms"]) <= LAG_BOUND * truth["lag_ms"], (timing, truth)
    # the truth never reaches the streams file
    assert b"truth" not in (out / "flying.h5").read_bytes()
    checked = summary["truth_check"]["cartesian"]["position_3d_mm"]
    # a 15 s path has 8 waypoints: it calibrates, but not to the 60 s path's accuracy
    # (measured with these options: seed 0 0.097 mm, seed 1 0.50 mm; nominal 1.5 mm)
    assert checked["calibrated"]["rmse_mm"] < checked["nominal"]["rmse_mm"] / 2
    # the stored streams replay into the same calibration
    replay = tmp_path / "replay.json"
    code = main(["identify", str(out / "flying.h5"), "--terms", "none", "--cv", "0",
                 "--out", str(replay)])
    assert code == 0, capsys.readouterr().err[-2000:]
    again = json.loads(replay.read_text())
    np.testing.assert_allclose(again["values"], cal["values"], rtol=0, atol=1e-9)
    assert again["timing"] == timing and again["envelope"] == cal["envelope"]


def test_run_sim_flying_with_a_bad_duration_is_one_line_and_exit_2(tmp_path, capsys):
    code = main(["run", "--sim", "--flying", "0", "--out", str(tmp_path / "run")])
    err = capsys.readouterr().err
    assert code == 2 and "must be > 0" in err and len(err.strip().splitlines()) == 1, err


def test_a_killed_flight_restarts_its_move_keeps_its_readings_and_validates(tmp_path):
    """SIGKILL during the flight (through the drivers, in real time: 10 s into the 16 s
    path), then `--resume --validate 10`: every stored reading is still there, first; the
    path restarted at the move it stopped in, as a second piece of the streams; the
    calibration validates (exit 0 for a flying run)."""
    import subprocess
    import sys

    import h5py

    from tests.conftest import ROOT

    out = tmp_path / "run"
    common = ["--sim", "--flying", "15", "--seed", "2", "--terms", "none", "--cv", "0",
              "--truth-poses", "50", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "station.cli", "run", *common,
                             "--time-scale", "0.3"], cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True,
                            env={**os.environ, "PYTHONUNBUFFERED": "1"})
    lines = []
    for line in proc.stdout:  # the progress line after 10 s of robot time
        lines.append(line)
        if line.startswith("flying: 10 s,"):
            break
    proc.kill()  # SIGKILL: no clean-up of any kind
    proc.wait(timeout=10)
    assert any(line.startswith("flying: 10 s,") for line in lines), "".join(lines)
    with h5py.File(out / "flying.h5", "r") as f:
        assert f.attrs["complete"] == 0
        before = np.asarray(f["indicator/time_s"]), np.asarray(f["indicator/length_mm"])
    assert before[0].size > 1000
    # a stopped flight is identified as it stands (and says so)
    assert main(["identify", str(out / "flying.h5"), "--terms", "none", "--cv", "0",
                 "--out", str(tmp_path / "c.json")]) == 0
    resumed = subprocess.run([sys.executable, "-m", "station.cli", "run", *common,
                              "--time-scale", "0.01", "--resume", "--validate", "10"],
                             cwd=ROOT, capture_output=True, text=True, timeout=240)
    assert resumed.returncode == 0, resumed.stdout[-2000:] + resumed.stderr[-2000:]
    assert "restarting the path at" in resumed.stdout
    with h5py.File(out / "flying.h5", "r") as f:
        assert f.attrs["complete"] == 1
        after = np.asarray(f["indicator/time_s"]), np.asarray(f["indicator/length_mm"])
        pieces = json.loads(f.attrs["pieces"])
    n = before[0].size
    np.testing.assert_array_equal(after[0][:n], before[0])
    np.testing.assert_array_equal(after[1][:n], before[1])
    assert after[0].size > n and len(pieces) == 2
    assert pieces[1]["path_start_s"] <= 10.0 + 1e-6
    summary = json.loads((out / "run-summary.json").read_text())
    collection = summary["collection"]
    assert collection["restarts"] == 1 and collection["pieces"] == 2
    path_s = np.loadtxt(out / "plan-flying.csv", delimiter=",", skiprows=1)[-1, 0]
    assert path_s < collection["robot_time_s"] < path_s + 10.0  # the restarted move again
    timing, truth = summary["timing"], summary["truth"]["timing"]
    assert abs(timing["offset_ms"] - truth["offset_ms"]) <= OFFSET_BOUND_MS, (timing, truth)
    validation = summary["validation"]
    assert validation["compensated"] < validation["uncompensated"]
    assert (out / "validation.json").exists() and (out / "validation.h5").exists()


def test_resume_without_a_stored_flight_or_without_flying_is_one_line_and_exit_2(tmp_path,
                                                                                  capsys):
    for args, message in (
        (["--flying", "15"], "no flying collection to resume"),
        ([], "--resume needs --flying"),
    ):
        code = main(["run", "--sim", *args, "--resume", "--out", str(tmp_path / "run")])
        err = capsys.readouterr().err
        assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
