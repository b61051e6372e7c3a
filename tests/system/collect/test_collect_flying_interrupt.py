"""Ctrl-C during `station collect --flying --sim`: the flight stops after the move in
progress, the file keeps what was read (incomplete), the command says how to go on, and
both ways it names work: `station identify` on the flight as it stands, and `--resume`,
which restarts the path at the move the stored joints end in (a second piece)."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import h5py
import pytest

from station.cli import main
from tests.conftest import ROOT

pytestmark = pytest.mark.system

SEED = 1
SECONDS = "8"
FLY_BEFORE_CTRL_C_S = 2.5


def _pieces(path) -> tuple[int, list[dict], int]:
    with h5py.File(path, "r") as f:
        return (int(f.attrs["complete"]), json.loads(f.attrs["pieces"]),
                int(f["indicator/time_s"].shape[0]))


def test_ctrl_c_stops_a_flight_that_is_identified_as_it_stands_and_resumed(tmp_path, capsys):
    out = tmp_path / "flying.h5"
    proc = subprocess.Popen(
        [sys.executable, "-m", "station.cli", "collect", "--flying", SECONDS, "--sim",
         "--seed", str(SEED), "--out", str(out)],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        while True:
            line = proc.stdout.readline()
            assert line, proc.stderr.read()[-2000:]
            if line.startswith("flying: at the start of move 1"):
                break
        time.sleep(FLY_BEFORE_CTRL_C_S)
        proc.send_signal(signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, stderr[-2000:]
    assert "stopping after the current move" in stderr
    assert "Traceback" not in stderr
    again = f"station collect --flying {SECONDS} --out {out} --sim --seed {SEED} --resume"
    assert f"continue it with: {again}" in stdout, stdout
    assert f"identify it as it stands: station identify {out}" in stdout
    complete, pieces, stopped_readings = _pieces(out)
    assert complete == 0 and len(pieces) == 1 and stopped_readings > 50

    cal = tmp_path / "stopped.json"
    code = main(["identify", str(out), "--terms", "none", "--cv", "0", "--out", str(cal)])
    printed = capsys.readouterr()
    assert code == 0, printed.err[-2000:]
    assert "stopped before the end of its path" in printed.out + printed.err
    assert json.loads(cal.read_text())["timing"]["readings_used"] > 50

    code = main(["collect", "--flying", SECONDS, "--sim", "--seed", str(SEED), "--out",
                 str(out), "--resume"])
    printed = capsys.readouterr()
    assert code == 0, printed.err[-2000:]
    assert "restarting the path at move" in printed.out
    complete, pieces, readings = _pieces(out)
    assert complete == 1 and len(pieces) == 2 and readings > stopped_readings
    assert pieces[1]["path_start_s"] > 0.0

    code = main(["collect", "--flying", SECONDS, "--sim", "--seed", str(SEED), "--out",
                 str(out), "--resume"])
    err = capsys.readouterr().err
    assert code == 2 and "the flight is complete" in err and len(err.strip().splitlines()) == 1


def test_a_stopped_flight_restarts_at_the_move_its_last_joints_lie_on():
    import numpy as np

    from station.collect.flying import restart_move
    from station.plan.flying import FlyingPath

    waypoints = np.array([[0.0] * 6, [10.0, 0, 0, 0, 0, 0], [10.0, 10, 0, 0, 0, 0],
                          [0.0, 10, 0, 0, 0, 0]])
    path = FlyingPath(waypoints, profile=None)
    assert restart_move(path, None) == 0
    assert restart_move(path, np.array([4.0, 0, 0, 0, 0, 0])) == 0
    assert restart_move(path, np.array([10.0, 3.0, 0, 0, 0, 0.004])) == 1
    assert restart_move(path, np.array([10.0, 10.0, 0, 0, 0, 0])) == 2  # at a waypoint: on
    assert restart_move(path, np.array([2.0, 10.0, 0, 0, 0, 0])) == 2
