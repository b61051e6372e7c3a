"""A loopback fake that breaks inside fails its user at once, naming the exception.

Planted: the fake indicator raises on every request, as it did when pymodbus 3.16 renamed
the method its framer called. The client, `station run --sim`, `station collect --sim`
and the TUI on the virtual cell each stop within seconds with one line naming it (exit 2
for the commands), instead of retrying and blaming the RS485 wiring. The virtual cell's
fakes run in a process of their own: the plant reaches it as a `sitecustomize` on its
PYTHONPATH, and its failure comes back to the station's process.
"""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import time

import pytest

from drivers.errors import FakeFailed
from drivers.indicator import GENERIC_FLOAT32, FakeIndicator, IndicatorClient
from tests.conftest import ROOT
from tests.system.tui.test_tui_support import sim_app, wait_for

pytestmark = pytest.mark.system

PLANTED = "planted: 'DecodePDU' object has no attribute 'lookupPduClass'"

# Run the station CLI in a process whose fake indicator raises on every request.
PLANT_AND_RUN = f"""
import sys
from drivers.indicator import fake

def broken(self, frame):
    raise AttributeError({PLANTED!r})

fake.FakeIndicator._on_request = broken
from station.cli import main
sys.exit(main(sys.argv[1:]))
"""


SITECUSTOMIZE = f"""
from drivers.indicator import fake

def broken(self, frame):
    raise AttributeError({PLANTED!r})

fake.FakeIndicator._on_request = broken
"""


def planted_path(tmp_path) -> str:
    """A PYTHONPATH whose sitecustomize plants the failure in every interpreter started
    with it (the virtual cell's process among them)."""
    folder = tmp_path / "plant"
    folder.mkdir()
    (folder / "sitecustomize.py").write_text(SITECUSTOMIZE)
    return os.pathsep.join(p for p in (str(folder), os.environ.get("PYTHONPATH")) if p)


@pytest.fixture
def broken_fake(monkeypatch):
    def broken(self, frame):
        raise AttributeError(PLANTED)

    monkeypatch.setattr(FakeIndicator, "_on_request", broken)


def test_a_client_of_a_broken_fake_fails_in_seconds_naming_its_exception(broken_fake):
    with FakeIndicator(lambda: 432.1, GENERIC_FLOAT32) as fake, \
            IndicatorClient(fake.device_path, GENERIC_FLOAT32, timeout_s=0.05) as client:
        started = time.monotonic()
        with pytest.raises(FakeFailed) as raised:
            client.read_length_mm()
        assert time.monotonic() - started < 5.0
        assert f"AttributeError: {PLANTED}" in str(raised.value)
        assert "pymodbus" in str(raised.value)  # names the library the fake stands on
        assert fake.failure is not None and PLANTED in fake.failure
    assert "check cable" not in str(raised.value)


def test_a_working_fake_reports_no_failure():
    with FakeIndicator(lambda: 432.1, GENERIC_FLOAT32) as fake, \
            IndicatorClient(fake.device_path, GENERIC_FLOAT32) as client:
        assert client.read_length_mm() == pytest.approx(432.1, abs=1e-3)
        assert fake.failure is None


@pytest.mark.parametrize("command", [
    ["run", "--sim", "--n", "40", "--time-scale", "0.01"],
    ["collect", "--sim", "--unattended", "--time-scale", "0.01"],
])
def test_the_sim_commands_stop_with_one_line_and_exit_2(tmp_path, command):
    if command[0] == "collect":
        plan = tmp_path / "plan.csv"
        made = subprocess.run([sys.executable, "-m", "station.cli", "plan", "--n", "40",
                               "--out", str(plan)], cwd=ROOT, capture_output=True, text=True,
                              timeout=120)
        assert made.returncode == 0, made.stderr
        command = [*command, "--plan", str(plan), "--out", str(tmp_path / "s.h5")]
    else:
        command = [*command, "--out", str(tmp_path / "run")]
    started = time.monotonic()
    proc = subprocess.run([sys.executable, "-c", PLANT_AND_RUN, *command], cwd=ROOT,
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "PYTHONPATH": planted_path(tmp_path)})
    took = time.monotonic() - started
    lines = [line for line in proc.stderr.splitlines() if line.strip()]
    assert proc.returncode == 2, proc.stderr[-2000:]
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr[-2000:]
    assert f"AttributeError: {PLANTED}" in lines[0] and "pymodbus" in lines[0]
    assert "wiring" not in lines[0].replace("not a wiring", "")
    assert took < 30, took


def test_the_tui_on_the_virtual_cell_leaves_with_the_fakes_error(tmp_path, monkeypatch):
    monkeypatch.setenv("PYTHONPATH", planted_path(tmp_path))  # the cell's process
    asyncio.run(_tui_leaves(tmp_path))


async def _tui_leaves(tmp_path):
    app = sim_app(tmp_path, poses=40)
    async with app.run_test(size=(80, 24)) as pilot:
        await wait_for(pilot, lambda: app.fatal_error is not None, 20, "the fake's failure")
    assert app.return_code == 2
    assert isinstance(app.fatal_error, FakeFailed)
    assert PLANTED in str(app.fatal_error)
