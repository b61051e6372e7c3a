"""The virtual cell over the real transports: what its fakes report, and `station sim serve`."""

from __future__ import annotations

import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from drivers.abb import rws
from drivers.abb.egm import EgmListener
from drivers.indicator import GENERIC_FLOAT32, IndicatorClient
from station.sim import MotionSettings, SimSettings, VirtualCell, quantize
from tests.conftest import ROOT

pytestmark = pytest.mark.system

TARGET = [20.0, 30.0, -20.0, 40.0, 50.0, 60.0]


def test_fakes_report_truth_plus_noise_quantized_joints_and_nominal_flange():
    # A ring-down large and slow enough (0.15 s scaled) that the first reads after
    # arrival always see it, however late this process gets the CPU.
    motion = MotionSettings(time_scale=0.05, vibration_deg=0.2, vibration_tau_s=3.0)
    listener = EgmListener(0).start()
    cell = VirtualCell(SimSettings(seed=4, motion=motion))
    try:
        cell.start(listener.port)
        indicator = IndicatorClient(cell.device_path, GENERIC_FLOAT32, timeout_s=0.2).connect()
        robot = rws.connect(cell.rws_url)
        mover = rws.RapidMover(robot, poll_s=0.005)
        started = time.monotonic()
        mover.move_to(TARGET)
        took = time.monotonic() - started
        move = cell.motion.moves[-1]
        assert took >= move.end_s - move.start_s > 0.01  # the move takes (scaled) time
        ringing = [v for _, v in indicator.read_samples(8)]  # right after arrival
        time.sleep(10 * cell.motion.tau_s)
        at_rest = np.array([v for _, v in indicator.read_samples(60)])
        true = float(cell.truth.length_mm(np.array(TARGET))[0])
        assert np.std(ringing) > 2 * np.std(at_rest)  # settle detection is needed
        assert abs(at_rest.mean() - true) < 0.02
        assert np.std(at_rest) == pytest.approx(0.02, rel=0.35)
        joints = robot.joints_deg()
        np.testing.assert_allclose(joints, quantize(np.array(TARGET), 0.01), atol=1e-9)
        flange = np.array(robot.cartesian_mm())
        nominal = cell.truth.controller_flange_mm(np.array(TARGET))[0]
        assert np.max(np.abs(flange - nominal)) <= 0.005 + 1e-9
        sample = listener.wait_sample(2.0)
        np.testing.assert_allclose(sample.joints_deg, joints, atol=1e-9)
        robot.close()
        indicator.close()
    finally:
        cell.stop()
        listener.stop()


def _free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_sim_serve_prints_its_endpoints_serves_them_and_stops_on_ctrl_c():
    port = _free_udp_port()
    listener = EgmListener(port).start()
    proc = subprocess.Popen(
        [sys.executable, "-m", "station.cli", "sim", "serve", "--seed", "2", "--egm-port",
         str(port), "--faults", "crc=0.1,egm_loss=0.01"],
        cwd=ROOT, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )
    try:
        lines = {}
        while "serving; Ctrl-C to stop" not in lines:
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
            key, _, value = line.strip().partition(": ")
            lines[key if value else line.strip()] = value
        device = lines["indicator"].split()[0]
        url = lines["rws"].split()[0]
        assert lines["egm"] == f"udp 127.0.0.1:{port}"
        with IndicatorClient(device, GENERIC_FLOAT32, timeout_s=0.1) as indicator:
            lengths = [indicator.read_length_mm() for _ in range(20)]
        assert 100 < np.mean(lengths) < 1000
        with rws.connect(url) as robot:
            assert robot.joints_deg() == (0.0, 0.0, 0.0, 0.0, 30.0, 0.0)
        assert listener.wait_sample(3.0).joints_deg == (0.0, 0.0, 0.0, 0.0, 30.0, 0.0)
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=15) == 0
        assert "stopped" in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()
        listener.stop()
