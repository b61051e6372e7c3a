"""The flying collection's time model: pairing, the drawstring's lag, fast readings."""

from __future__ import annotations

import numpy as np
import pytest

from station.model.flight_timing import (
    JointStream,
    Readings,
    cable_speed_mm_s,
    first_order_lag,
    jitter_ms,
    lag_corrected_mm,
    motion_signs_at,
    pair,
    reading_weights,
    stream_at,
)


def _stream(rate_hz: float = 250.0, seconds: float = 4.0) -> JointStream:
    t = 100.0 + np.arange(0.0, seconds, 1.0 / rate_hz)
    joints = np.column_stack([10.0 * np.sin(t + k) for k in range(6)])
    return JointStream(t, joints, joints[:, :3] * 2.0)


def test_stream_at_interpolates_between_samples() -> None:
    stream = _stream()
    t = np.array([100.5013, 101.7771, 102.2229])
    joints, flange = stream_at(stream, t)
    expected = np.column_stack([10.0 * np.sin(t + k) for k in range(6)])
    assert np.max(np.abs(joints - expected)) < 1e-6
    assert np.max(np.abs(flange - 2.0 * expected[:, :3])) < 1e-6
    outside, _ = stream_at(stream, np.array([99.0]))
    assert np.all(np.isnan(outside))


def test_pair_takes_the_joints_at_reading_time_plus_offset() -> None:
    stream = _stream()
    t_host = np.linspace(100.5, 103.0, 200)
    readings = Readings(t_host, 500.0 + np.sin(t_host))
    paired = pair(stream, readings, offset_ms=7.5, lag_ms=0.0)
    expected = 10.0 * np.sin(t_host + 7.5e-3)
    assert np.max(np.abs(paired.data.joints_deg[:, 0] - expected)) < 1e-6
    assert paired.data.n_poses == 200 and paired.dropped_fast == 0


def test_first_order_lag_step_response() -> None:
    t = np.linspace(0.0, 0.2, 2001)
    u = (t >= 0.05).astype(float)
    y = first_order_lag(t, u, lag_ms=10.0)
    at_tau = float(np.interp(0.06, t, y))
    assert at_tau == pytest.approx(1.0 - np.exp(-1.0), abs=0.02)
    assert y[0] == pytest.approx(0.0) and y[-1] == pytest.approx(1.0, abs=1e-4)


def test_lag_correction_recovers_the_true_length() -> None:
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.003, 0.007, 3000))
    true = 500.0 + 150.0 * np.sin(1.7 * t) + 30.0 * np.sin(5.3 * t)
    y = first_order_lag(t, true, 12.0) + rng.normal(0.0, 0.01, t.size)
    speed = cable_speed_mm_s(Readings(t, y))
    inner = slice(100, -100)
    before = np.sqrt(np.mean((y - true)[inner] ** 2))
    after = np.sqrt(np.mean((lag_corrected_mm(y, speed, 12.0) - true)[inner] ** 2))
    assert before > 1.0 and after < 0.02


def test_fast_readings_are_dropped_and_counted() -> None:
    stream = _stream()
    t = np.linspace(100.5, 103.0, 500)
    length = 500.0 + 200.0 * np.sin(3.0 * t)  # speed 600 |cos 3t| mm/s
    paired = pair(stream, Readings(t, length), 0.0, 0.0, max_speed_mm_s=400.0)
    fast = np.abs(600.0 * np.cos(3.0 * t)) > 400.0
    assert abs(paired.dropped_fast - int(fast.sum())) <= 4
    assert paired.data.n_poses == 500 - paired.dropped_fast


def test_jitter_from_residuals_against_speed() -> None:
    rng = np.random.default_rng(5)
    speed = rng.uniform(-500.0, 500.0, 20000)
    residuals = rng.normal(0.0, 0.02, speed.size) + speed * rng.normal(0.0, 0.3e-3, speed.size)
    jitter, noise = jitter_ms(residuals, speed)
    assert jitter == pytest.approx(0.3, rel=0.1)
    assert noise == pytest.approx(0.02, rel=0.15)


def test_bad_streams_are_refused() -> None:
    with pytest.raises(ValueError):
        JointStream(np.array([0.0, 1.0, 1.0, 2.0]), np.zeros((4, 6)))
    with pytest.raises(ValueError):
        Readings(np.array([0.0, 1.0]), np.zeros(3))


def test_reading_weights_are_the_inverse_variance_relative_to_a_still_reading() -> None:
    noise_mm, jitter = 0.02, 0.2
    equal_speed = noise_mm / (jitter * 1e-3)  # jitter x speed = the noise: half the weight
    speed = np.array([0.0, equal_speed, -equal_speed, 3 * equal_speed, 600.0])
    w = reading_weights(speed, noise_mm, jitter)
    assert w[0] == 1.0 and w[1] == pytest.approx(0.5) and w[2] == w[1]
    assert w[3] == pytest.approx(1 / 10)
    assert np.all(np.diff(w[[0, 1, 3]]) < 0) and 0 < w[4] < w[3]
    np.testing.assert_array_equal(reading_weights(speed, 0.0, jitter), np.ones(speed.size))


def test_motion_signs_flip_midway_between_the_rounded_steps_of_a_reversal() -> None:
    """A joint rising then falling (true reversal at t = 101.0 s), read rounded to 0.01 deg
    at 250 Hz: the sign flips between its last step up and its first step down, and the
    joints that never step are approached from below."""
    t = 100.0 + np.arange(0.0, 2.0, 1 / 250)
    joints = np.zeros((t.size, 6))
    joints[:, 0] = np.round((5.0 - 5.0 * (t - 101.0) ** 2) / 0.01) * 0.01
    joints[:, 1] = np.round((t - 100.0) * 3.0 / 0.01) * 0.01  # always rising
    stream = JointStream(t, joints)
    at = np.array([100.2, 100.99, 101.01, 101.8])
    signs = motion_signs_at(stream, at)
    np.testing.assert_array_equal(signs[:, 0], [1, 1, -1, -1])
    np.testing.assert_array_equal(signs[:, 1], [1, 1, 1, 1])
    np.testing.assert_array_equal(signs[:, 2:], np.ones((4, 4)))
    host = np.linspace(100.1, 101.9, 50)
    paired = pair(stream, Readings(host, np.full(50, 500.0)), offset_ms=0.0, lag_ms=0.0)
    np.testing.assert_array_equal(paired.data.approach, motion_signs_at(stream, host))


def test_a_gap_in_the_stream_parts_it_into_pieces() -> None:
    from station.model.flight_timing import piece_of, stream_pieces

    t = np.r_[np.arange(0.0, 1.0, 0.004), np.arange(3.0, 4.0, 0.004), [9.0, 9.004]]
    stream = JointStream(t, np.zeros((t.size, 6)))
    pieces = stream_pieces(stream)  # the last two samples: too few for a piece
    assert [(p.start, p.stop) for p in pieces] == [(0, 250), (250, 500)]
    np.testing.assert_array_equal(piece_of(stream, np.array([0.5, 2.0, 3.5, 9.002])),
                                  [0, -1, 1, -1])
    np.testing.assert_array_equal(piece_of(stream, np.array([0.05, 0.5]), margin_s=0.1),
                                  [-1, 0])


def test_stream_rates_are_the_joints_speed_and_acceleration() -> None:
    from station.model.flight_timing import stream_rates_at

    stream = _stream()  # 10 sin(t + k) deg
    t = np.array([100.7, 101.9, 102.6])
    speed, accel = stream_rates_at(stream, t)
    expected_speed = np.column_stack([10.0 * np.cos(t + k) for k in range(6)])
    expected_accel = np.column_stack([-10.0 * np.sin(t + k) for k in range(6)])
    np.testing.assert_allclose(speed, expected_speed, atol=1e-3)
    np.testing.assert_allclose(accel, expected_accel, atol=1e-2)
    outside_speed, _ = stream_rates_at(stream, np.array([99.0]))
    np.testing.assert_array_equal(outside_speed, np.zeros((1, 6)))


def test_late_samples_are_residuals_against_the_motion_inside_the_exchange() -> None:
    """A late sample reads the cable further on: its residual (model minus reading) is
    -d dy/dt, flagged when large against its neighbours and d lies inside its exchange;
    the same residual at rest, with the motion's sign, or past the exchange is not."""
    from station.model.flight_timing import late_samples, robust_jitter_ms

    rng = np.random.default_rng(5)
    n = 4000
    speed = 500.0 * np.sin(np.linspace(0.0, 40.0, n))
    residual = rng.normal(0.0, 0.02, n)
    window = np.full(n, 0.004)
    late = np.arange(100, n - 100, 200)
    residual[late] -= speed[late] * 1e-3  # sampled 1 ms after the stamp
    moving = late[np.abs(speed[late]) > 150.0]
    wrong_side = late + 50
    residual[wrong_side] += speed[wrong_side] * 1e-3  # the other sign: not a late sample
    flagged = late_samples(residual, speed, window)
    assert flagged[moving].all()
    assert not flagged[wrong_side].any()
    assert flagged.sum() <= late.size
    assert not late_samples(residual, speed, np.full(n, 0.0005))[late].any()  # past it
    assert not late_samples(residual, speed, np.full(n, np.nan)).any()  # unknown: never
    jitter, noise = robust_jitter_ms(residual, speed)
    assert noise == pytest.approx(0.02, rel=0.15) and jitter < 0.02  # the core's, not the tail's
