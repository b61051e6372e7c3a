"""Wrapping uint32 sequence bookkeeping and the rate meter."""

from __future__ import annotations

import pytest

from drivers.abb.egm.sequence import SEQ_MODULUS, RateMeter, SequenceTracker

TOP = SEQ_MODULUS - 1


def _feed(seqs, **kwargs) -> tuple[SequenceTracker, list[bool]]:
    tracker = SequenceTracker(**kwargs)
    return tracker, [tracker.update(s) for s in seqs]


def _counts(t: SequenceTracker) -> tuple[int, int, int, int]:
    return t.gaps, t.lost, t.out_of_order, t.resyncs


def test_in_order_stream_has_no_gaps():
    t, delivered = _feed(range(100, 200))
    assert all(delivered)
    assert _counts(t) == (0, 0, 0, 0)


def test_gaps_count_jumps_and_lost_counts_missing_numbers():
    t, delivered = _feed([1, 2, 5, 6, 7, 10, 11])
    assert all(delivered)
    assert _counts(t) == (2, 4, 0, 0)


def test_wrap_is_not_a_gap():
    t, delivered = _feed([TOP - 2, TOP - 1, TOP, 0, 1, 2])
    assert all(delivered)
    assert _counts(t) == (0, 0, 0, 0)
    assert t.last == 2


def test_gap_across_the_wrap():
    t, _ = _feed([TOP - 1, 1])  # TOP and 0 missing
    assert _counts(t) == (1, 2, 0, 0)


def test_duplicates_and_late_messages_are_not_delivered():
    t, delivered = _feed([10, 11, 11, 13, 12, 14])
    assert delivered == [True, True, False, True, False, True]
    assert _counts(t) == (1, 1, 2, 0)


def test_late_message_across_the_wrap():
    t, delivered = _feed([TOP, 1, 0, 2])
    assert delivered == [True, True, False, True]
    assert _counts(t) == (1, 1, 1, 0)


def test_restart_far_back_resyncs_without_loss():
    t, delivered = _feed([50_000, 50_001, 0, 1, 2])
    assert all(delivered)
    assert _counts(t) == (0, 0, 0, 1)


def test_restart_shortly_after_start_resyncs_after_a_stale_run():
    seqs = [300, 301] + list(range(0, 20))
    t, delivered = _feed(seqs, resync_after=8)
    assert delivered[2:9] == [False] * 7
    assert all(delivered[9:])
    assert _counts(t) == (0, 0, 7, 1)


def test_huge_forward_jump_is_a_resync_not_loss():
    t, _ = _feed([5, 6, 6 + 2**20, 7 + 2**20], max_gap=2**16)
    assert _counts(t) == (0, 0, 0, 1)


def test_invalid_configuration():
    with pytest.raises(ValueError):
        SequenceTracker(reorder_window=0)


def test_rate_meter_steady_stream():
    meter = RateMeter(window_s=1.0)
    for k in range(1000):
        meter.add(k / 250.0)
    assert meter.rate_hz(999 / 250.0) == pytest.approx(250.0)


def test_rate_meter_falls_to_zero_when_idle():
    meter = RateMeter(window_s=1.0)
    for k in range(10):
        meter.add(k * 0.004)
    assert meter.rate_hz(0.04) == pytest.approx(250.0)
    assert meter.rate_hz(5.0) == 0.0
    assert RateMeter().rate_hz(0.0) == 0.0
