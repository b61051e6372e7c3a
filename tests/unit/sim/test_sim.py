"""Virtual cell core: hidden truth, controller readout, motion and ring-down, fault specs."""

from __future__ import annotations

import time

import numpy as np
import pytest

from station.errors import StationError
from station.model.kinematics import Geometry, forward_position_mm
from station.robots import load_robot
from station.sim import CellFaults, Motion, MotionSettings, SimSettings, VirtualCell, quantize
from station.sim.motion import smoothstep
from station.sim.truth import make_truth


def test_truth_deviations_have_realistic_size_and_are_seeded():
    truth = make_truth(3, (400, -300, 0), (25, 0, 45), -50)
    again = make_truth(3, (400, -300, 0), (25, 0, 45), -50)
    other = make_truth(4, (400, -300, 0), (25, 0, 45), -50)
    np.testing.assert_array_equal(truth.values, again.values)
    assert not np.array_equal(truth.values, other.values)
    dev = truth.deviations_display()
    units = truth.layout.units
    for k, name in enumerate(truth.layout.names[:24]):
        limits = (0.1, 0.5) if units[k] == "mm" else (0.01, 0.05)
        assert limits[0] <= abs(dev[name]) <= limits[1], name
    assert all(abs(dev[f"hook_{a}"]) <= 0.5 for a in "xyz")
    assert all(abs(dev[f"anchor_{a}"]) < 15 for a in "xyz")


def test_controller_reports_the_nominal_flange_and_truth_differs():
    truth = make_truth(0, (400, -300, 0), (25, 0, 45), -50)
    q = np.array([[10, 20, -30, 40, 50, 60], [0, 0, 0, 0, 30, 0]], float)
    nominal = forward_position_mm(np.radians(q), Geometry.nominal(load_robot("irb120")))
    np.testing.assert_allclose(truth.controller_flange_mm(q), nominal)
    true_hook = truth.hook_position_mm(q)
    nominal_hook = forward_position_mm(
        np.radians(q), Geometry.nominal(load_robot("irb120"), np.array([25.0, 0, 45]))
    )
    gap = np.linalg.norm(true_hook - nominal_hook, axis=1)
    assert np.all((gap > 0.1) & (gap < 10))
    lengths = truth.length_mm(q)
    expected = np.linalg.norm(true_hook - truth.anchor_mm, axis=1) + truth.cable_zero_mm
    np.testing.assert_allclose(lengths, expected)


def test_quantize_rounds_like_a_readout():
    np.testing.assert_allclose(quantize(np.array([1.234, -1.236, 0.005]), 0.01), [1.23, -1.24, 0.0],
                               atol=1e-12)
    np.testing.assert_array_equal(quantize(np.array([1.234]), 0), [1.234])


def test_fresh_poses_are_read_as_the_station_would_with_true_lengths():
    cell = VirtualCell(SimSettings(seed=2))
    q = np.array([[10.123456, 20, -30, 40, 50, 60]])
    data = cell.fresh_poses(q)
    np.testing.assert_allclose(data.joints_deg[0, 0], 10.12)
    np.testing.assert_allclose(data.length_mm, cell.truth.length_mm(q))
    np.testing.assert_allclose(data.cartesian_mm, np.round(cell.truth.controller_flange_mm(q), 2))
    # approached as the truth is (every joint from below), whatever order they come in: a
    # calibration identified with "row order" signs must not give fresh poses random ones
    np.testing.assert_array_equal(data.approach, np.ones((1, 6)))


def test_smoothstep_ends():
    assert smoothstep(0.0) == 0.0 and smoothstep(1.0) == 1.0
    assert smoothstep(0.5) == pytest.approx(0.5)
    assert smoothstep(-1.0) == 0.0 and smoothstep(2.0) == 1.0


def test_motion_takes_time_then_rings_down():
    settings = MotionSettings(speed_deg_s=100, min_duration_s=0.2, vibration_deg=0.05,
                              vibration_hz=10, vibration_tau_s=0.1, time_scale=0.1)
    motion = Motion([0, 0, 0, 0, 30, 0], settings)
    move = motion.move([50, 0, 0, 0, 30, 0], wait=False)
    assert move.end_s - move.start_s == pytest.approx(0.05)  # 50 deg at 100 deg/s, x0.1
    mid = motion.joints_at((move.start_s + move.end_s) / 2)
    assert mid[0] == pytest.approx(25.0)
    assert motion.moving_at(move.start_s + 0.01) and not motion.moving_at(move.end_s + 0.001)
    at_arrival = motion.joints_at(move.end_s)
    assert at_arrival[0] == pytest.approx(50.05)  # full ring-down amplitude along the move
    late = motion.joints_at(move.end_s + 10 * motion.tau_s)
    assert abs(late[0] - 50.0) < 0.05 * np.exp(-9)
    assert move.settled_s(motion.tau_s, 0.001) == pytest.approx(
        move.end_s + motion.tau_s * np.log(50)
    )
    # a short move rings less; a zero move does not ring at all
    time.sleep(max(0.0, move.end_s + 10 * motion.tau_s - time.monotonic()))
    short = motion.move([51, 0, 0, 0, 30, 0], wait=False)
    assert np.max(np.abs(short.amplitude_deg)) == pytest.approx(0.005, rel=1e-3)
    still = np.array([1.0, 2, 3, 4, 30, 6])
    assert motion.duration_s(still, still.copy()) == 0.0


def test_motion_wait_returns_at_arrival():
    motion = Motion([0] * 6, MotionSettings(time_scale=0.01))
    start = time.monotonic()
    move = motion.move([30, 0, 0, 0, 30, 0])
    assert time.monotonic() >= move.end_s
    assert time.monotonic() - start < 1.0


def test_fault_spec_splits_cell_and_indicator_faults():
    faults = CellFaults.parse("crc=0.1,drop=0.05,rws503=1,egm_loss=0.01")
    assert faults.indicator == "crc=0.1,drop=0.05"
    assert faults.rws503 == 1 and faults.egm_loss == 0.01
    assert "rws503=1" in str(faults)
    assert str(CellFaults.parse("")) == "none"
    for bad in ("egm_loss=2", "bogus=1", "crc=x", "rws503=-1"):
        with pytest.raises(StationError):
            CellFaults.parse(bad)


def test_in_flight_the_drum_lags_the_true_length_as_a_first_order_response():
    """Read while the robot moves (reads some ms apart, as a bus allows): each shown length
    is the exact first-order lag of the true length, not the length itself."""
    import time

    from station.model.flight_timing import first_order_lag
    from station.sim.flight_timing import FlightTiming

    cell = VirtualCell(SimSettings(flight=FlightTiming(lag_ms=12.0), length_noise_mm=0.0))
    cell.motion.move([30, 20, 10, 0, 40, 0], wait=False)
    times, shown = [], []
    end = time.monotonic() + 0.5
    while time.monotonic() < end:
        times.append(time.monotonic())  # the read's moment, within microseconds
        shown.append(cell.indicator_length_mm())
        time.sleep(0.004)
    t, y = np.array(times), np.array(shown)
    grid = np.arange(t[0], t[-1], 1e-3)
    true = cell.true_lengths_at(grid, [cell.motion.index_at(u) for u in grid], 0)
    settled = t > t[0] + 0.1  # the drum starts at rest on the first read
    lagged = np.interp(t, grid, first_order_lag(grid, true, 12.0))
    assert np.sqrt(np.mean((y - lagged)[settled] ** 2)) < 0.01
    assert np.sqrt(np.mean((y - np.interp(t, grid, true))[settled] ** 2)) > 0.1
