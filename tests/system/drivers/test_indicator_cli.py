"""`station read-indicator` in a subprocess against the fake indicator on a pty."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from drivers.indicator import GENERIC_FLOAT32, FakeIndicator, RegisterMap

pytestmark = [pytest.mark.system, pytest.mark.timeout(60)]

ROOT = Path(__file__).resolve().parents[3]
MAPS = ROOT / "fixtures" / "indicators"


def station(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "station.cli", "read-indicator", *args],
        capture_output=True, text=True, timeout=30, cwd=ROOT,
    )


def one_line_error(result: subprocess.CompletedProcess[str]) -> str:
    assert result.returncode == 2, result
    assert result.stdout == ""
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    assert "Traceback" not in result.stderr
    return lines[0]


@pytest.fixture(scope="module")
def fake():
    with FakeIndicator(lambda: 1234.5, GENERIC_FLOAT32.replace(baudrate=9600)) as fake:
        yield fake


def test_prints_the_length_in_mm(fake: FakeIndicator) -> None:
    result = station("--port", fake.device_path)
    assert result.returncode == 0, result.stderr
    assert result.stdout == "1234.500\n"
    assert result.stderr == ""


def test_json_with_samples_and_all_options(fake: FakeIndicator) -> None:
    result = station("--port", fake.device_path, "--baud", "9600", "--parity", "N",
                     "--unit", "1", "--function", "3", "--register", "0", "--format", "float32",
                     "--word-order", "big", "--scale", "1.0", "--samples", "4", "--json")
    assert result.returncode == 0, result.stderr
    doc = json.loads(result.stdout)
    assert doc == {"length_mm": 1234.5, "samples": [1234.5] * 4}


def test_scale_option_applies(fake: FakeIndicator) -> None:
    result = station("--port", fake.device_path, "--scale", "0.1", "--json")
    assert json.loads(result.stdout)["length_mm"] == pytest.approx(123.45)


def test_map_file_with_decimal_point_register() -> None:
    novus = RegisterMap.from_toml(MAPS / "novus-n1540.toml")
    with FakeIndicator(lambda: 987.6, novus, decimals=1) as fake:
        result = station("--port", fake.device_path, "--map", str(MAPS / "novus-n1540.toml"),
                         "--json")
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["samples"] == [pytest.approx(987.6)]


def test_wrong_register_map_is_one_line_exit_2(fake: FakeIndicator) -> None:
    line = one_line_error(station("--port", fake.device_path, "--register", "500"))
    assert fake.device_path in line and "illegal data address" in line
    assert "register 500" in line


def test_unreachable_device_is_one_line_exit_2(fake: FakeIndicator) -> None:
    fake.unplug()
    try:
        line = one_line_error(station("--port", fake.device_path, "--timeout", "0.05",
                                      "--retries", "1"))
    finally:
        fake.replug()
    assert fake.device_path in line and "no reply" in line


def test_missing_port_and_bad_map_are_one_line_exit_2(tmp_path: Path) -> None:
    line = one_line_error(station("--port", str(tmp_path / "ttyUSB7")))
    assert "cannot open serial port" in line
    bad = tmp_path / "bad.toml"
    bad.write_text("[modbus]\nfunction = 6\n")
    line = one_line_error(station("--port", "/dev/null", "--map", str(bad)))
    assert "bad.toml" in line and "function=6" in line
    line = one_line_error(station("--port", "/dev/null", "--samples", "0"))
    assert "--samples" in line
