"""The virtual cell in its own process (`station.sim.process.SimProcess`): its fakes answer
over the pty, HTTP and UDP; its truth on request; it ends with the station's process,
however that ends, and a Ctrl-C at the terminal (SIGINT to the station) leaves it to the
station to stop."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from drivers.abb.egm import EgmListener
from drivers.indicator import GENERIC_FLOAT32, IndicatorClient
from station.errors import StationError
from station.sim import SimSettings, VirtualCell
from station.sim.process import SimProcess
from tests.conftest import ROOT

pytestmark = pytest.mark.system

GONE_WITHIN_S = 10.0


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as f:
            return f.read().split()[2] != "Z"
    except FileNotFoundError:
        return False


def test_the_cell_answers_from_its_own_process_and_tells_its_truth():
    listener = EgmListener(0).start()
    try:
        with SimProcess(SimSettings(seed=3), egm_port=listener.port) as cell:
            assert cell.pid != os.getpid() and _alive(cell.pid)
            with IndicatorClient(cell.device_path, GENERIC_FLOAT32, timeout_s=0.5) as client:
                lengths = [v for _, v in client.read_samples(5)]
            assert listener.wait_sample(5.0) is not None
            truth = cell.truth
            local = VirtualCell(SimSettings(seed=3)).truth  # the same seed, rebuilt here
            np.testing.assert_allclose(truth.values, local.values)
            home = np.array([[0.0, 0.0, 0.0, 0.0, 30.0, 0.0]])
            true_mm = cell.fresh_poses(home).length_mm[0]
            assert abs(np.mean(lengths) - true_mm) < 0.2  # noise 0.02 mm, no flight
            assert cell.indicator_stats()["replies"] == 5
            with pytest.raises(StationError, match="does not answer"):
                cell.ask("stop")
            pid = cell.pid
        assert not _alive(pid)
    finally:
        listener.stop()


PARENT = """
import sys, time
from station.sim import SimSettings
from station.sim.process import SimProcess
cell = SimProcess(SimSettings(seed=0)).start()
print(cell.pid, flush=True)
time.sleep(120)
"""


@pytest.mark.parametrize("how", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_the_cell_dies_with_the_station(how):
    parent = subprocess.Popen([sys.executable, "-c", PARENT], cwd=ROOT, text=True,
                              stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    try:
        child = int(parent.stdout.readline() or 0)
        assert child and _alive(child), parent.stderr.read()[-2000:]
        parent.send_signal(how)
        parent.wait(timeout=30)
        deadline = time.monotonic() + GONE_WITHIN_S
        while _alive(child) and time.monotonic() < deadline:
            time.sleep(0.05)
        assert not _alive(child), f"the sim process {child} outlived its parent ({how!r})"
    finally:
        if parent.poll() is None:
            parent.kill()


def test_the_truth_stays_readable_after_the_process_stopped():
    cell = SimProcess(SimSettings(seed=2)).start()
    home = np.array([[10.0, 5.0, 0.0, 0.0, 30.0, 0.0]])
    asked = cell.fresh_poses(home)
    cell.stop()
    assert not cell.running
    kept = cell.fresh_poses(home)
    np.testing.assert_allclose(kept.length_mm, asked.length_mm)
    np.testing.assert_allclose(kept.cartesian_mm, asked.cartesian_mm)
    np.testing.assert_allclose(cell.settled_truth.values, cell.truth.values)


def test_the_fakes_controls_are_reached_in_the_process():
    from drivers.abb import rws

    with SimProcess(SimSettings(seed=1)) as cell:
        cell.controller.set_operation_mode("MANR")
        with rws.connect(cell.rws_url) as client:
            assert client.operation_mode().upper().startswith("MAN")
        cell.controller.set_operation_mode("AUTO")
        cell.indicator.unplug()
        assert cell.indicator.unplugged
        cell.indicator.replug()
        assert not cell.indicator.unplugged
        with pytest.raises(AttributeError):
            cell.controller.stop  # noqa: B018 (not a control a test may use)
