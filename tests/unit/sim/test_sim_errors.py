"""The virtual cell's non-geometric errors ([errors], station.sim.errors): drawn per seed,
each as its model says, the approach direction and the hook fault, and bad values refused."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.config.cell import FIXTURES_DIR, ErrorsConfig, load_config
from station.errors import StationError
from station.model.kinematics import forward_position_mm
from station.model.terms.statics import Loads
from station.robots import load_robot
from station.sim.cell import CellFaults, SimSettings, VirtualCell
from station.sim.errors import RP_PER_SIGMA, draw_errors, scatter_mm
from station.sim.motion import MotionSettings
from station.sim.truth import make_truth

ROBOT = load_robot("irb120")
REAL = load_config(FIXTURES_DIR / "cells" / "sim-real.toml")
LOADS = Loads(ROBOT.masses, 0.3, (15.0, 0.0, 30.0), (2.5, 5.0), (100.0, 1000.0))


def test_no_errors_unless_configured_and_the_same_seed_draws_the_same():
    assert draw_errors(ErrorsConfig(), ROBOT, LOADS, 0) is None
    a, b = (draw_errors(REAL.errors, ROBOT, LOADS, 3) for _ in range(2))
    np.testing.assert_array_equal(a.exit_matrix_mm, b.exit_matrix_mm)
    assert a.scale == b.scale and 15e-6 <= abs(a.scale) <= 30e-6
    assert a.scatter_mm == pytest.approx(0.01 / RP_PER_SIGMA)
    k = 1.0 / a.compliance_rad_per_nm
    assert np.all((k >= 0.7 * ROBOT.stiffness_nm_per_rad) & (k <= 1.3 * ROBOT.stiffness_nm_per_rad))
    assert a.thermal_mm == pytest.approx(23e-6 * 2.0 * 302.0)


def test_lost_motion_lags_the_motor_against_the_approach():
    errors = dataclasses.replace(draw_errors(ErrorsConfig(backlash_deg=0.02), ROBOT, LOADS, 1))
    truth = make_truth(1, (400, -300, 0), (25, 0, 45), -50.0, ROBOT, errors)
    q = np.array([[10.0, -20.0, 15.0, 30.0, 45.0, -10.0]])
    from_below = truth.hook_position_mm(q)  # default: every joint approached moving up
    from_above = truth.hook_position_mm(q, approach=-np.ones(6))
    geometry = truth.layout.geometry(truth.values)
    half = 0.5 * errors.lost_motion_rad
    np.testing.assert_allclose(from_below, forward_position_mm(np.radians(q) - half, geometry))
    np.testing.assert_allclose(from_above, forward_position_mm(np.radians(q) + half, geometry))
    assert np.linalg.norm(from_below - from_above) > 0.05  # mm: the lost motion matters


def test_the_sensor_reads_with_its_scale_and_its_moving_exit_point():
    errors = draw_errors(ErrorsConfig(sensor_scale_ppm=100.0, exit_mm=0.5), ROBOT, LOADS, 2)
    hook = np.array([[300.0, 100.0, 400.0], [100.0, -200.0, 250.0]])
    anchor = np.array([400.0, -300.0, 0.0])
    u = (hook - anchor) / np.linalg.norm(hook - anchor, axis=1, keepdims=True)
    exit_point = anchor + u @ errors.exit_matrix_mm.T
    expected = (1 + errors.scale) * np.linalg.norm(hook - exit_point, axis=1) - 50.0
    np.testing.assert_allclose(errors.reading_mm(hook, anchor, -50.0), expected)


def test_the_scatter_is_the_same_at_the_same_move_and_sized_by_the_repeatability():
    errors = draw_errors(ErrorsConfig(repeatability_mm=0.01), ROBOT, LOADS, 0)
    np.testing.assert_array_equal(scatter_mm(errors, 0, 5), scatter_mm(errors, 0, 5))
    draws = np.array([scatter_mm(errors, 0, k) for k in range(3000)])
    distance = np.linalg.norm(draws - draws.mean(axis=0), axis=1)
    rp = distance.mean() + 3 * distance.std(ddof=1)  # ISO 9283 RP
    assert rp == pytest.approx(0.01, rel=0.05)
    assert not scatter_mm(None, 0, 5).any()


def test_the_cell_counts_visits_not_approach_moves_and_knows_each_joints_approach():
    settings = SimSettings(seed=0, length_noise_mm=0.0, n_poses=4,
                           faults=CellFaults.parse("hook=3,hook_after=1"),
                           motion=MotionSettings(time_scale=0.001, vibration_deg=0.0))
    cell = VirtualCell(settings)
    target = np.array([10.0, -20.0, 15.0, 30.0, 45.0, -10.0])
    readings = []
    for k in range(3):
        cell.motion.move(target + k - 0.5, wait=True)  # the station's approach move
        cell.motion.move(target + k, wait=True)
        readings.append(cell.indicator_length_mm())
    assert cell.visit_of(1) == 0 and cell.visit_of(3) == 1 and cell.visit_of(5) == 2
    np.testing.assert_array_equal(cell.approach_at(5), np.ones(6))
    cell.motion.move(target - 5.0, wait=True)
    np.testing.assert_array_equal(cell.approach_at(6), -np.ones(6))
    # the hook moved from the second pose on, by 3 mm
    shift = cell.truth_at(1).hook_mm - cell.truth_at(0).hook_mm
    assert np.linalg.norm(shift) == pytest.approx(3.0)
    assert readings[0] == pytest.approx(float(cell.truth.length_mm(target)[0]), abs=1e-9)
    assert readings[1] != pytest.approx(float(cell.truth.length_mm(target + 1)[0]), abs=1e-3)


def test_bad_errors_and_hook_faults_are_refused(tmp_path):
    text = (FIXTURES_DIR / "cells" / "sim-real.toml").read_text().replace(
        "exit_mm = 0.3", "exit_mm = -0.3")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(StationError, match=r"\[errors\] exit_mm must be a finite number >= 0"):
        load_config(path)
    with pytest.raises(StationError, match="hook=60 mm must be 0..50 mm"):
        CellFaults.parse("hook=60")
    with pytest.raises(StationError, match="hook_after=1.5"):
        CellFaults.parse("hook=3,hook_after=1.5")
    assert str(CellFaults.parse("hook=3,hook_after=60")) == "hook=3,hook_after=60"
