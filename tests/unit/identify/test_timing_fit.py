"""The clock offset and the drawstring's lag identified with the kinematics, on streams
the virtual cell makes from its truth along a short path."""

from __future__ import annotations

import numpy as np
import pytest

from station.identify.calibrate import Settings, identification_problem
from station.identify.timing_fit import fit_timing
from station.model.data import PoseData
from station.plan.design import PlanSettings, motion_profile
from station.plan.flying import FlyingPath
from station.sim.cell import SimSettings, VirtualCell
from station.sim.flying import FlightTiming, fly

# short moves about a central pose: many accelerations, where a lag and a delay differ
_CENTRE = np.array([10.0, 15.0, 10.0, 0.0, 45.0, 0.0])
WAYPOINTS = np.vstack([[0.0, 0.0, 0.0, 0.0, 30.0, 0.0], _CENTRE + np.random.default_rng(11).uniform(
    -1.0, 1.0, (24, 6)) * np.array([40.0, 25.0, 25.0, 90.0, 30.0, 120.0])])


def _flight(timing: FlightTiming):
    settings = PlanSettings()
    path = FlyingPath(WAYPOINTS, motion_profile(settings))
    cell = VirtualCell(SimSettings(seed=4))
    stream, readings = fly(cell, path, timing, seed=4)
    quick = Settings(method="lm", model="cartesian", cv_folds=0, hook_mm=settings.hook_mm,
                     terms=(), loss="linear")
    return stream, readings, lambda data: identification_problem(data, quick)


def test_offset_and_lag_are_identified() -> None:
    truth = FlightTiming(offset_ms=-13.7, lag_ms=9.3)
    stream, readings, problem_of = _flight(truth)
    found = fit_timing(problem_of, stream, readings, max_speed_mm_s=2000.0)
    assert found.offset_ms == pytest.approx(truth.offset_ms, abs=0.5)
    assert found.lag_ms == pytest.approx(truth.lag_ms, rel=0.2)
    assert 0 < found.offset_sigma_ms < 1.0 and 0 < found.lag_sigma_ms < 1.0
    assert found.readings_used + found.readings_dropped + found.readings_outside == \
        readings.time_s.size
    assert found.to_json()["offset_identified"] is True


def test_a_held_offset_stays_and_slow_sensor_drops_readings() -> None:
    stream, readings, problem_of = _flight(FlightTiming(offset_ms=6.0, lag_ms=12.0))
    found = fit_timing(problem_of, stream, readings, max_speed_mm_s=150.0,
                       identify_offset=False)
    assert found.offset_ms == 0.0 and found.offset_identified is False
    assert found.readings_dropped > 0
    assert found.readings_used == found.pairing.data.n_poses


def test_readings_are_weighted_by_their_speed_and_the_problem_scales_their_rows() -> None:
    stream, readings, problem_of = _flight(FlightTiming(offset_ms=3.0, lag_ms=10.0,
                                                        jitter_ms=0.5))
    found = fit_timing(problem_of, stream, readings, max_speed_mm_s=2000.0)
    data = found.pairing.data
    speed = np.abs(found.pairing.speed_mm_s[found.pairing.rows])
    assert data.weight is not None and data.weight.shape == (data.n_poses,)
    assert np.all((data.weight > 0) & (data.weight <= 1))
    assert found.jitter_ms == pytest.approx(0.5, rel=0.3)
    slow, fast = speed < np.quantile(speed, 0.2), speed > np.quantile(speed, 0.8)
    assert data.weight[slow].mean() > 2 * data.weight[fast].mean()
    # the problem's rows are the unweighted ones times sqrt(w)
    weighted = problem_of(data)
    plain = problem_of(PoseData(data.joints_deg, data.length_mm, data.cartesian_mm))
    x = weighted.x0 + 0.01
    r_w, j_w = weighted.residuals_and_jacobian(x)
    r, j = plain.residuals_and_jacobian(x)
    root = np.sqrt(data.weight)
    np.testing.assert_allclose(r_w, root * r, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(j_w, root[:, None] * j, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(weighted.residuals(x), r_w, rtol=1e-9, atol=1e-12)
    unweighted = fit_timing(problem_of, stream, readings, max_speed_mm_s=2000.0, weigh=False)
    assert unweighted.pairing.data.weight is None


def test_a_stream_with_a_gap_is_fitted_piece_by_piece() -> None:
    """A second of feedback and readings missing (a restarted path, lost EGM): nothing is
    interpolated or lagged across the gap, and the timing is still found."""
    from station.model.flight_timing import JointStream, Readings, stream_at, stream_pieces

    truth = FlightTiming(offset_ms=8.2, lag_ms=11.0)
    stream, readings, problem_of = _flight(truth)
    t0 = stream.time_s[0] + 0.45 * (stream.time_s[-1] - stream.time_s[0])
    keep = (stream.time_s < t0) | (stream.time_s > t0 + 1.0)
    gapped = JointStream(stream.time_s[keep], stream.joints_deg[keep], stream.flange_mm[keep])
    host_keep = (readings.time_s < t0 - 0.1) | (readings.time_s > t0 + 1.1)
    held = Readings(readings.time_s[host_keep], readings.length_mm[host_keep])
    assert len(stream_pieces(gapped)) == 2
    joints, _ = stream_at(gapped, np.array([t0 + 0.5]))
    assert np.all(np.isnan(joints))
    found = fit_timing(problem_of, gapped, held, max_speed_mm_s=2000.0)
    assert found.offset_ms == pytest.approx(truth.offset_ms, abs=0.5)
    assert found.lag_ms == pytest.approx(truth.lag_ms, rel=0.2)


def test_readings_sampled_after_their_stamps_are_left_out_where_the_exchange_is_known() -> None:
    """A reading the device took 1 ms after its stamp (a late host or line) reads its cable
    1 ms on: with the reply instants kept, such readings in motion are left out and the
    timing is found as without them; without reply instants, nothing is left out."""
    from station.model.flight_timing import Readings, cable_speed_mm_s

    truth = FlightTiming(offset_ms=5.0, lag_ms=10.0, jitter_ms=0.02)
    stream, readings, problem_of = _flight(truth)
    speed = cable_speed_mm_s(readings)
    fast = np.flatnonzero(np.abs(speed) > 200.0)
    late = np.random.default_rng(3).choice(fast, size=fast.size // 20, replace=False)
    length = readings.length_mm.copy()
    length[late] += speed[late] * 1e-3  # sampled 1 ms after the stamp
    reply = readings.time_s + 3e-3  # each reply started 3 ms after its stamp
    timed = Readings(readings.time_s, length, reply)
    found = fit_timing(problem_of, stream, timed, max_speed_mm_s=2000.0)
    assert found.readings_late >= 0.8 * late.size
    assert np.isin(found.pairing.rows, late).sum() <= 0.2 * late.size
    assert found.to_json()["readings_late_samples"] == found.readings_late
    assert found.offset_ms == pytest.approx(truth.offset_ms, abs=0.3)
    untimed = fit_timing(problem_of, stream, Readings(readings.time_s, length),
                         max_speed_mm_s=2000.0)
    assert untimed.readings_late == 0
