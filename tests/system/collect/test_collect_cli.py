"""`station collect` on the virtual cell as a person runs it: progress, Ctrl-C, kill, resume."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from station.cli import main
from station.plan.design import PlanSettings, make_plan, write_plan
from station.session import read_session
from tests.conftest import ROOT

pytestmark = pytest.mark.system

N_POSES = 20


@pytest.fixture(scope="module")
def plan_csv(tmp_path_factory):
    path = tmp_path_factory.mktemp("plan") / "plan.csv"
    plan = make_plan(PlanSettings(n=30, seed=3), compare_random=False).joints_deg
    write_plan(plan[:N_POSES], path)
    return path


def _station(*args: str) -> list[str]:
    return [sys.executable, "-m", "station.cli", *args]


def _collect(plan_csv, out, time_scale: float = 0.01) -> list[str]:
    return _station("collect", "--plan", str(plan_csv), "--out", str(out), "--sim", "--seed", "3",
                    "--time-scale", str(time_scale), "--unattended")


def _wait_for(path, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while not path.exists():
        assert time.monotonic() < deadline, f"{path} never appeared"
        time.sleep(0.02)


def _assert_every_pose_once(path) -> None:
    session = read_session(path)
    indices = session.poses.plan_index.tolist()
    assert sorted(indices) == list(range(N_POSES)), indices
    assert session.complete
    assert np.all(session.poses.n_samples == 20)


def test_collect_prints_progress_and_stores_every_pose(tmp_path, plan_csv):
    out = tmp_path / "s.h5"
    proc = subprocess.run(_collect(plan_csv, out), cwd=ROOT, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert f"pose {N_POSES} of {N_POSES}" in proc.stderr
    assert "elapsed" in proc.stderr and "left" in proc.stderr and "last spread" in proc.stderr
    assert f"{N_POSES} poses stored" in proc.stdout
    _assert_every_pose_once(out)
    session = read_session(out)
    assert session.config["sim"]["seed"] == 3
    assert session.config["cell"]["rws"]["password_env"] == "STATION_RWS_PASSWORD"
    assert b"robotics" not in out.read_bytes()  # the (default) password is never stored


def test_ctrl_c_stops_after_the_current_pose_and_resume_finishes(tmp_path, plan_csv):
    out = tmp_path / "s.h5"
    proc = subprocess.Popen(_collect(plan_csv, out, 0.05), cwd=ROOT, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    _wait_for(out)
    time.sleep(0.5)
    proc.send_signal(signal.SIGINT)
    stdout, stderr = proc.communicate(timeout=60)
    assert proc.returncode == 1, stderr[-2000:]  # done, but the session is not complete
    assert "stopping after the current pose" in stderr
    assert "--resume" in stdout
    partial = read_session(out)
    assert not partial.complete and 0 < partial.n_poses < N_POSES
    resumed = subprocess.run(_station("collect", "--out", str(out), "--resume", "--sim",
                                      "--time-scale", "0.01"),
                             cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert resumed.returncode == 0, resumed.stderr[-2000:]
    _assert_every_pose_once(out)
    kinds = [e.kind for e in read_session(out).events]
    assert "resume" in kinds and "stopped" in kinds


def test_killed_at_a_random_moment_then_resumed_has_every_pose_exactly_once(tmp_path, plan_csv):
    seed = int(os.environ.get("STATION_KILL_SEED", time.time_ns() % 10_000))
    delay_s = random.Random(seed).uniform(0.0, 1.5)
    out = tmp_path / "s.h5"
    # at time scale 0.05 the 20 poses take about 3 s after the session file appears
    proc = subprocess.Popen(_collect(plan_csv, out, 0.05), cwd=ROOT, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    _wait_for(out)
    time.sleep(delay_s)
    proc.kill()  # SIGKILL: no clean-up of any kind
    proc.wait(timeout=10)
    resumed = subprocess.run(_station("collect", "--out", str(out), "--resume", "--sim",
                                      "--time-scale", "0.01"),
                             cwd=ROOT, capture_output=True, text=True, timeout=120)
    if resumed.returncode != 0 and "nothing to resume" in resumed.stderr:
        pytest.fail(f"kill came too late (seed {seed}, {delay_s:.2f} s): the run had finished")
    assert resumed.returncode == 0, f"seed {seed}, delay {delay_s:.2f} s: {resumed.stderr[-2000:]}"
    _assert_every_pose_once(out)


@pytest.mark.parametrize(
    "args, message",
    [
        (["collect", "--out", "x.h5", "--sim"], "needs --plan"),
        (["collect", "--plan", "nope.csv", "--out", "x.h5", "--sim"], "no such plan file"),
        (["collect", "--out", "missing.h5", "--resume", "--sim"], "no such session"),
        (["collect", "--plan", "p.csv", "--out", "x.h5", "--seed", "2"], "needs --sim"),
        (["collect", "--plan", "p.csv", "--out", "x.h5", "--sim", "--faults", "bogus=1"],
         "unknown fault"),
        (["collect", "--plan", "p.csv", "--out", "x.h5", "--config", "nope.toml"],
         "no such cell configuration"),
        (["collect", "--plan", "p.csv", "--out", "x.h5"], "needs --config"),
        (["plan", "--n", "5", "--out", "p.csv"], "more poses than"),
        (["plan", "--anchor", "1,2", "--out", "p.csv"], "3 comma-separated"),
        (["sim", "serve", "--faults", "egm_loss=3"], "probability"),
    ],
)
def test_bad_input_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys, plan_csv, args,
                                          message):
    (tmp_path / "p.csv").write_text(plan_csv.read_text())
    monkeypatch.chdir(tmp_path)
    assert main(args) == 2
    err = capsys.readouterr().err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert message in lines[0]
