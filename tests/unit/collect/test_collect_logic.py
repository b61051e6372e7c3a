"""The procedure's pure logic: robust mean, settle detection, pose checks, records."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.collect.procedure import PoseTiming
from station.collect.samples import Sample, SettleDetector, check_samples, make_record, robust_mean
from station.collect.settings import CollectSettings
from station.errors import StationError
from station.session.schema import PoseFlag

TARGET = np.array([10.0, 20.0, -30.0, 40.0, 50.0, 60.0])


def samples(lengths, joints=None, t0=0.0, dt=0.01, faulted=None, cart=True):
    out = []
    for i, length in enumerate(lengths):
        q = TARGET if joints is None else joints[i]
        out.append(Sample(t0 + i * dt, float(length), np.asarray(q, float),
                          np.array([300.0, 0.0, 500.0]) if cart else None, t0 + i * dt,
                          bool(faulted[i]) if faulted is not None else False))
    return out


def test_robust_mean_median_and_trimmed_ignore_a_spike():
    values = np.r_[np.full(19, 500.0), 510.0]
    centre, std = robust_mean(values, "median")
    assert centre == 500.0
    centre, _ = robust_mean(values, "trimmed", 0.1)
    assert centre == 500.0
    assert std == pytest.approx(np.std(values, ddof=1))
    columns, spreads = robust_mean(np.array([[1.0, 2.0], [3.0, 4.0], [5.0, 6.0]]), "trimmed", 0)
    np.testing.assert_allclose(columns, [3.0, 4.0])
    np.testing.assert_allclose(spreads, [2.0, 2.0])
    assert robust_mean(np.array([7.0]))[1] == 0.0


def test_settle_detector_waits_for_the_ring_down():
    settings = CollectSettings(settle_window_s=0.1, settle_min_readings=8,
                               settle_length_std_mm=0.03)
    rng = np.random.default_rng(0)
    t = np.arange(0, 2.0, 0.005)
    ring = 0.3 * np.cos(2 * np.pi * 6 * t) * np.exp(-t / 0.2)
    lengths = 500 + ring + rng.normal(0, 0.01, t.size)
    detector = SettleDetector(settings)
    settled_at = None
    for i, ti in enumerate(t):
        if detector.add(Sample(ti, lengths[i], TARGET, None, ti)):
            settled_at = ti
            break
    assert settled_at is not None
    # the ring-down (0.3 mm, tau 0.2 s) is below the noise only after ~0.5 s
    assert 0.35 < settled_at < 1.2
    std, ptp = detector.figures()
    assert std <= 0.03 and ptp == 0.0
    assert detector.window[-1].time_s - detector.window[0].time_s >= 0.1
    assert len(detector.window) < 40  # the window slides, old readings leave it


def test_settle_detector_ignores_faulted_readings_and_sees_joint_motion():
    settings = CollectSettings(settle_window_s=0.0, settle_min_readings=4)
    detector = SettleDetector(settings)
    for s in samples([500.0] * 3 + [900.0], faulted=[0, 0, 0, 1]):
        assert not detector.add(s)
    assert detector.faulted == 1
    assert detector.add(samples([500.0], t0=1.0)[0])
    moving = SettleDetector(settings)
    joints = [TARGET + [0.02 * i, 0, 0, 0, 0, 0] for i in range(10)]
    assert not any(moving.add(s) for s in samples([500.0] * 10, joints))


def test_check_passes_a_good_pose_and_records_it():
    settings = CollectSettings()
    rng = np.random.default_rng(1)
    good = samples(500 + rng.normal(0, 0.02, 20), t0=100.0)
    check = check_samples(good, TARGET, settings, 0.05)
    assert check.ok and check.overridable
    record = make_record(7, good, check, PoseFlag.NONE, wall_offset_s=1000.0)
    assert record.plan_index == 7 and record.n_samples == 20
    assert record.t_start_s == pytest.approx(1100.0)
    assert record.raw_length_mm.shape == (20,) and record.raw_joints_deg.shape == (20, 6)
    np.testing.assert_allclose(record.joints_deg, TARGET)
    no_cart = make_record(7, samples([500.0] * 12, cart=False),
                          check_samples(samples([500.0] * 12, cart=False), TARGET, settings, None),
                          PoseFlag.NONE, 0.0)
    assert no_cart.flags & PoseFlag.NO_CARTESIAN and no_cart.cartesian_mm is None


@pytest.mark.parametrize(
    "case, expect, hard",
    [
        ("spread", "length spread", False),
        ("moved", "robot moved", True),
        ("target", "not at the target", True),
        ("range", "outside the cable range", True),
        ("few", "good samples", True),
    ],
)
def test_check_rejects_each_problem(case, expect, hard):
    settings = CollectSettings()
    lengths = np.full(20, 500.0)
    joints = None
    if case == "spread":
        lengths = 500 + np.linspace(-0.2, 0.2, 20)
    elif case == "moved":
        joints = [TARGET + [0, 0.001 * i, 0, 0, 0, 0] for i in range(20)]
    elif case == "target":
        joints = [TARGET + 0.2] * 20
    elif case == "range":
        lengths = np.full(20, 5000.0)
    elif case == "few":
        lengths = lengths[:5]
    check = check_samples(samples(lengths, joints), TARGET, settings, 0.05)
    text = "; ".join(check.reasons + check.warnings)
    assert expect in text
    assert not check.ok
    assert check.overridable is (not hard)


def test_settings_validate_and_scale():
    with pytest.raises(StationError):
        CollectSettings(robust="mode")
    with pytest.raises(StationError):
        CollectSettings(n_samples=5, min_samples=6)
    with pytest.raises(StationError):
        CollectSettings(cable_range_mm=(10.0, 5.0))
    fast = CollectSettings(settle_window_s=0.3, sample_interval_s=0.02).time_scaled(0.01)
    assert fast.settle_window_s == pytest.approx(0.003)
    assert fast.sample_interval_s == pytest.approx(0.0002)
    assert fast.n_samples == CollectSettings().n_samples
    assert dataclasses.replace(fast, n_samples=5, min_samples=5).n_samples == 5


def test_pose_timing_overhead():
    timing = PoseTiming(move_s=1.0, settle_s=0.5, sample_s=0.25, total_s=1.8)
    assert timing.overhead_s == pytest.approx(0.05)
