"""Every size option at its largest allowed value (station.inputs.bounds) under a 2 GB
address-space limit: the command says something within 10 s (the first line is read, then
the command is killed) and has not run out of memory by then; a value past the bound is
exit 2 at once."""

from __future__ import annotations

import os
import resource
import selectors
import signal
import subprocess
import sys
import time

import pytest

from station.inputs import bounds
from station.inputs.kinds import Kind
from tests.cli import ROOT, station
from tests.kinds import RECORDING

LIMIT_BYTES = 2 << 30
FIRST_LINE_S = 10.0


def _limited() -> None:
    resource.setrlimit(resource.RLIMIT_AS, (LIMIT_BYTES, LIMIT_BYTES))
    os.setsid()


def first_line(args: list[str]) -> tuple[str, float, int | None]:
    """The first line the command prints (stdout or stderr), how long it took, and its exit
    code if it ended by then (None: killed after the line)."""
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    proc = subprocess.Popen([sys.executable, "-m", "station.cli", *args], cwd=ROOT, env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            preexec_fn=_limited)
    started, line = time.monotonic(), b""
    with selectors.DefaultSelector() as sel:
        sel.register(proc.stdout, selectors.EVENT_READ)
        while not line.endswith(b"\n") and time.monotonic() - started < FIRST_LINE_S:
            if sel.select(timeout=0.2):
                chunk = os.read(proc.stdout.fileno(), 4096)
                if not chunk:
                    break
                line += chunk
    elapsed = time.monotonic() - started
    code = proc.poll()
    if code is None:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    proc.stdout.close()
    return line.decode(errors="replace").splitlines()[0] if line else "", elapsed, code


def largest(tmp, cal) -> list[tuple[str, list[str]]]:
    f, p, v = bounds.FLYING_S.high, bounds.POSES.high, bounds.VALIDATION_POSES.high
    return [
        ("plan --flying", ["plan", "--flying", f"{f:g}", "--max-cable-speed",
                           f"{bounds.MAX_CABLE_SPEED_MM_S.high:g}", "--out", tmp / "f.csv"]),
        ("plan --n --pool", ["plan", "--n", f"{p}", "--pool", f"{bounds.POOL.high}",
                             "--out", tmp / "p.csv"]),
        ("run --n --cv --validate --truth-poses",
         ["run", "--sim", "--n", f"{p}", "--cv", f"{bounds.CV_FOLDS.high}", "--validate",
          f"{v}", "--truth-poses", f"{bounds.TRUTH_POSES.high}", "--out", tmp / "run"]),
        ("run --flying", ["run", "--sim", "--flying", f"{f:g}", "--validate", f"{v}",
                          "--out", tmp / "fly"]),
        ("collect --flying", ["collect", "--sim", "--flying", f"{f:g}", "--out",
                              tmp / "F.h5"]),
        ("validate --n", ["validate", "--sim", cal, "--n", f"{v}", "--out", tmp / "V.json"]),
        ("check --n", ["check", "--sim", "--cal", cal, "--n", f"{bounds.CHECK_POSES.high}",
                       "--out", tmp / "K.json", "--registry", tmp / "reg.sqlite"]),
        ("certify --cv", ["certify", RECORDING, "--cv", f"{bounds.CV_FOLDS.high}", "--out",
                          tmp / "cert", "--registry", tmp / "reg.sqlite"]),
    ]


NAMES = ["plan --flying", "plan --n --pool", "run --n --cv --validate --truth-poses",
         "run --flying", "collect --flying", "validate --n", "check --n", "certify --cv"]
FAST = {"plan --flying", "plan --n --pool", "certify --cv"}  # the rest: -m limits


@pytest.mark.parametrize("name", [
    pytest.param(n, marks=() if n in FAST else pytest.mark.limits) for n in NAMES])
def test_largest_value_speaks_within_10_s_under_3_gb(name, kinds, tmp_path) -> None:
    args = dict(largest(tmp_path, kinds[Kind.CALIBRATION]))[name]
    line, elapsed, code = first_line([str(a) for a in args])
    assert line, f"{name}: silent for {elapsed:.1f} s"
    assert elapsed < FIRST_LINE_S
    assert "MemoryError" not in line and "Traceback" not in line, line
    assert code in (None, 0, 1), (code, line)


@pytest.mark.parametrize("args", [
    ("plan", "--flying", "1e7"), ("plan", "--flying", "inf"), ("plan", "--n", "1000000"),
    ("plan", "--pool", "100000000"), ("plan", "--flying", "60", "--max-cable-speed", "0"),
    ("run", "--sim", "--flying", "nan"), ("run", "--sim", "--n", "100000"),
    ("run", "--sim", "--validate", "0"), ("run", "--sim", "--cv", "1000"),
    ("collect", "--sim", "--flying", "3600"),
    ("collect", "--sim", "--flying", "10", "--max-cable-speed", "0"),
])
def test_past_the_bound_is_exit_2_at_once(args, tmp_path, capsys) -> None:
    from station.cli import main

    started = time.monotonic()
    code = main([*args, "--out", str(tmp_path / "out")])
    assert time.monotonic() - started < 2.0
    lines = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(lines) == 1, lines
    assert "must be" in lines[0] or "not a number" in lines[0], lines
    assert list(tmp_path.iterdir()) == []


def test_plan_flying_1e7_is_exit_2_in_under_2_s(tmp_path) -> None:
    """As a user runs it (0.6 s on an idle machine). On a machine shared with other work
    the interpreter's start alone can take seconds: that start (`station --version`, the
    same imports) is allowed on top of the 2 s."""
    started = time.monotonic()
    assert station("--version").returncode == 0
    start_up = time.monotonic() - started
    started = time.monotonic()
    done = station("plan", "--flying", "1e7", "--out", tmp_path / "P.csv")
    assert done.returncode == 2 and "at most 300 s" in done.stderr, done.stderr
    assert time.monotonic() - started < 2.0 + max(start_up - 0.6, 0.0)
    assert not (tmp_path / "P.csv").exists()
