"""`station read-joints` as other tools call it: a subprocess against loopback fakes."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
from collections.abc import Iterator

import pytest

from drivers.abb.rws.fake import FakeController

pytestmark = pytest.mark.system

PASSWORD = "cli-Secret-4711"
JOINTS = [1.5, -2.25, 3.0, 4.0, -5.0, 6.125]
FLANGE = [374.0, 0.5, 630.25]


def _state() -> tuple[list[float], list[float]]:
    return JOINTS, FLANGE


def _station(*args: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    full_env = {k: v for k, v in os.environ.items() if k != "STATION_RWS_PASSWORD"}
    full_env.update(env or {})
    return subprocess.run(
        [sys.executable, "-m", "station.cli", "read-joints", *args],
        capture_output=True, text=True, timeout=60, env=full_env,
    )


def _one_error_line(proc: subprocess.CompletedProcess[str]) -> str:
    assert proc.returncode == 2, proc.stderr
    assert proc.stdout == ""
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("station: error: "), proc.stderr
    assert "Traceback" not in proc.stderr
    return lines[0]


@pytest.fixture
def rw6() -> Iterator[FakeController]:
    with FakeController("rw6", _state, password=PASSWORD) as fake:
        yield fake


@pytest.fixture
def rw7() -> Iterator[FakeController]:
    with FakeController("rw7", _state) as fake:
        yield fake


def test_json_from_rw6(rw6: FakeController) -> None:
    proc = _station("--rws", rw6.url, "--rw", "6", "--password", PASSWORD, "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout) == {"joints_deg": JOINTS, "cartesian_mm": FLANGE}


def test_password_from_environment_and_readable_line(rw6: FakeController) -> None:
    proc = _station("--rws", rw6.url, env={"STATION_RWS_PASSWORD": PASSWORD})
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == (
        "joints_deg: 1.500 -2.250 3.000 4.000 -5.000 6.125  "
        "cartesian_mm: 374.000 0.500 630.250"
    )


def test_rw7_over_tls(rw7: FakeController) -> None:
    insecure = _station("--rws", rw7.url, "--insecure", "--json")
    assert insecure.returncode == 0, insecure.stderr
    assert json.loads(insecure.stdout)["cartesian_mm"] == FLANGE
    trusted = _station("--rws", rw7.url, "--rw", "7", "--ca-file", str(rw7.ca_file), "--json")
    assert trusted.returncode == 0, trusted.stderr
    assert "certificate" in _one_error_line(_station("--rws", rw7.url))


def test_wrong_password_exits_2_without_echoing_it(rw6: FakeController) -> None:
    line = _one_error_line(_station("--rws", rw6.url, "--password", "guess-" + PASSWORD))
    assert "rejected the credentials" in line and PASSWORD not in line


def test_unreachable_controller_exits_2() -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    line = _one_error_line(_station("--rws", f"http://127.0.0.1:{port}", "--timeout", "2"))
    assert f"cannot reach RWS at http://127.0.0.1:{port}" in line


@pytest.mark.parametrize(
    ("args", "needle"),
    [
        (["--rws", "192.168.125.1"], "http://HOST"),
        (["--rws", "http://a:b@127.0.0.1"], "must not contain a user or password"),
        (["--rws", "https://127.0.0.1:1", "--insecure", "--ca-file", "x.pem"], "contradict"),
        (["--rws", "http://127.0.0.1:1", "--timeout", "0"], "--timeout"),
    ],
)
def test_bad_input_is_one_line(args: list[str], needle: str) -> None:
    assert needle in _one_error_line(_station(*args))


def test_rws_or_egm_port_is_required() -> None:
    proc = _station()
    assert proc.returncode == 2 and "--rws" in proc.stderr and "Traceback" not in proc.stderr


def test_egm_port_branch() -> None:
    egm = pytest.importorskip("drivers.abb.egm")
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    with egm.EgmStreamer(port, _state, rate_hz=100.0):
        proc = _station("--egm-port", str(port), "--egm-host", "127.0.0.1",
                        "--egm-window", "0.5", "--json")
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert result["joints_deg"] == pytest.approx(JOINTS)
    assert result["cartesian_mm"] == pytest.approx(FLANGE)
    assert result["rate_hz"] > 0
