"""A session writer SIGKILLed at random moments loses at most the pose in progress.

The writer runs in a subprocess (session_kill_writer.py) and prints "written i" after each
`append_pose` returns. After every kill the file must open, hold every reported pose bit
for bit as the script made it, and resume; the last run completes the session, which must
then hold every plan pose exactly once.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from station.session import PoseRecord, read_session
from tests.system.session.session_kill_writer import make_plan, make_record

SCRIPT = Path(__file__).with_name("session_kill_writer.py")
N_PLAN = 400
KILLS = 12
FIELDS = tuple(PoseRecord.__dataclass_fields__)

pytestmark = pytest.mark.system


def _same_bits(a: object, b: object) -> bool:
    if a is None or b is None:
        return a is None and b is None
    return np.asarray(a).tobytes() == np.asarray(b).tobytes() and np.shape(a) == np.shape(b)


def _check_stored(path: Path, reported: set[int]) -> list[int]:
    session = read_session(path)  # must open after any kill
    stored = [int(i) for i in session.poses.plan_index]
    assert reported <= set(stored), f"reported but lost: {sorted(reported - set(stored))}"
    assert len(stored) == len(set(stored))
    for row, plan_index in enumerate(stored):
        got, want = session.record(row), make_record(plan_index)
        for name in FIELDS:
            assert _same_bits(getattr(got, name), getattr(want, name)), (plan_index, name)
    return stored


def _start(path: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, str(SCRIPT), str(path), str(N_PLAN)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def test_sigkill_during_appends_loses_at_most_the_pose_in_progress(tmp_path: Path) -> None:
    path = tmp_path / "killed.h5"
    rng = random.Random(20240509)
    reported: set[int] = set()
    kills = 0
    while kills < KILLS:
        proc = _start(path)
        assert proc.stdout is not None
        line = proc.stdout.readline()
        assert line.strip() == "ready", line + proc.communicate()[1]
        early = ""
        if kills % 2:  # every other run: start the clock once a pose is in (steady appends)
            early = proc.stdout.readline()
            assert early.startswith("written"), early
        # Appends run back to back (a few ms each; the first after opening is slower): a
        # random delay lands anywhere inside one, the flushes and commit included.
        time.sleep(rng.uniform(0.0, 0.04))
        proc.send_signal(signal.SIGKILL)
        out, err = proc.communicate()
        out = early + out
        assert "done" not in out, "the writer finished before it was killed; raise N_PLAN"
        assert proc.returncode == -signal.SIGKILL, err
        kills += 1
        reported |= {int(x.split()[1]) for x in out.splitlines() if x.startswith("written")}
        _check_stored(path, reported)
    assert len(reported) >= KILLS // 2

    # The CLI reads a killed file too (status flags still set by the dead SWMR writer).
    info = subprocess.run(
        [sys.executable, "-m", "station.cli", "info", str(path)], capture_output=True, text=True
    )
    assert info.returncode == 0, info.stderr
    assert "INCOMPLETE" in info.stdout

    proc = _start(path)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    assert out.splitlines()[-1] == "done"
    session = read_session(path)
    assert session.complete
    stored = _check_stored(path, set(range(N_PLAN)))
    assert stored == list(range(N_PLAN))  # every plan pose exactly once, in order
    assert np.array_equal(session.plan_joints_deg, make_plan(N_PLAN))
    resumes = [e for e in session.events if e.kind == "resume"]
    assert len(resumes) == KILLS


def test_sigkill_at_any_moment_of_a_short_session_create_resume_close(tmp_path: Path) -> None:
    """Kills from process start: they also land in create, resume and the complete close."""
    path = tmp_path / "short.h5"
    rng = random.Random(77)
    n_plan, kills, sessions_done = 8, 0, 0
    reported: set[int] = set()
    while kills < 8:
        proc = subprocess.Popen(
            [sys.executable, str(SCRIPT), str(path), str(n_plan)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        time.sleep(rng.uniform(0.0, 0.7))
        proc.send_signal(signal.SIGKILL)
        out, err = proc.communicate()
        if proc.returncode == 0:  # finished first: a complete session, start another
            session = read_session(path)
            assert session.complete and session.poses.plan_index.tolist() == list(range(n_plan))
            path.unlink()
            reported.clear()
            sessions_done += 1
            continue
        assert proc.returncode == -signal.SIGKILL, err
        kills += 1
        reported |= {int(x.split()[1]) for x in out.splitlines() if x.startswith("written")}
        if path.exists():  # absent only if killed before create renamed the header into place
            stored = [int(i) for i in read_session(path).poses.plan_index]
            assert reported <= set(stored)
            for row, plan_index in enumerate(stored):
                got, want = read_session(path).record(row), make_record(plan_index)
                for name in FIELDS:
                    assert _same_bits(getattr(got, name), getattr(want, name)), (plan_index, name)
        else:
            assert not reported
    out, err = subprocess.Popen(
        [sys.executable, str(SCRIPT), str(path), str(n_plan)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    ).communicate(timeout=60)
    lines = out.splitlines()
    assert lines and lines[-1] == "done", f"final resume failed: {err}"
    assert read_session(path).poses.plan_index.tolist() == list(range(n_plan))
