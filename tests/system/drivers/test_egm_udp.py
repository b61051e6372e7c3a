"""EGM listener against the fake controller over real UDP on 127.0.0.1."""

from __future__ import annotations

import socket
import subprocess
import sys
import time
from collections.abc import Callable

import pytest

from drivers.abb.egm import EgmListener, EgmStreamer
from drivers.abb.egm.codec import SEQ_MODULUS, encode_robot
from drivers.errors import DeviceError, DeviceTimeout

pytestmark = pytest.mark.system

JOINTS = (10.5, -20.25, 30.125, -40.0625, 50.03125, -60.015625)
XYZ = (374.1, -12.345678, 630.000001)
FAST_HZ = 1000.0  # tests stream faster than a controller to stay short


def _state() -> tuple[tuple[float, ...], tuple[float, float, float]]:
    return JOINTS, XYZ


def _until(cond: Callable[[], bool], timeout_s: float = 5.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if cond():
            return True
        time.sleep(0.01)
    return cond()


def _expected_gaps(streamer: EgmStreamer, start_seq: int) -> tuple[int, int]:
    """(gaps, lost) a listener must report, from what the streamer actually dropped."""
    assert streamer.last_sent_seq is not None
    dropped = set(streamer.dropped_seqs)
    n = (streamer.last_sent_seq - start_seq) % SEQ_MODULUS + 1
    attempted = [(start_seq + k) % SEQ_MODULUS for k in range(n)]
    first_sent = next(k for k, s in enumerate(attempted) if s not in dropped)
    gaps = lost = run = 0
    for seq in attempted[first_sent:]:
        if seq in dropped:
            run += 1
        elif run:
            gaps, lost, run = gaps + 1, lost + run, 0
    return gaps, lost


def _stream_then_drain(listener: EgmListener, streamer: EgmStreamer, duration_s: float) -> None:
    with streamer:
        assert _until(lambda: streamer.sent >= 1)
        time.sleep(duration_s)
    assert streamer.error is None
    assert _until(lambda: listener.stats.received == streamer.sent), (
        listener.stats,
        streamer.sent,
    )


def test_values_round_trip():
    with EgmListener() as listener, EgmStreamer(listener.port, _state, FAST_HZ):
        assert listener.port != 0
        sample = listener.wait_sample(5.0)
        assert sample.joints_deg == JOINTS
        assert sample.cartesian_mm == XYZ
        assert sample.robot_time_s is not None
        assert abs(sample.robot_time_s - time.time()) < 60.0
        assert abs(sample.time_s - time.monotonic()) < 5.0
        assert listener.latest() is not None


def test_state_changes_reach_the_listener():
    state = {"joints": JOINTS}
    with (
        EgmListener() as listener,
        EgmStreamer(listener.port, lambda: (state["joints"], XYZ), FAST_HZ),
    ):
        listener.wait_sample(5.0)
        moved = (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
        state["joints"] = moved
        assert _until(lambda: listener.latest().joints_deg == moved)


def test_samples_since_returns_the_recent_stream_in_order():
    with EgmListener(buffer_len=50) as listener, EgmStreamer(listener.port, _state, FAST_HZ):
        first = listener.wait_sample(5.0)
        assert _until(lambda: listener.stats.received >= 120)
        recent = listener.samples_since(first.time_s)
        assert 1 <= len(recent) <= 50  # bounded ring buffer
        seqs = [s.seq for s in recent]
        assert seqs == sorted(seqs)
        assert all(s.time_s >= first.time_s for s in recent)
        assert listener.samples_since(time.monotonic() + 10.0) == []
        assert listener.stats.rate_hz > 0.0


@pytest.mark.parametrize("start_seq", [0, SEQ_MODULUS - 150])
def test_gaps_counted_exactly_when_the_streamer_drops(start_seq):
    with EgmListener() as listener:
        streamer = EgmStreamer(
            listener.port, _state, FAST_HZ, loss_probability=0.2, seed=7, start_seq=start_seq
        )
        _stream_then_drain(listener, streamer, 0.4)
        stats = listener.stats
    assert streamer.dropped > 0
    assert (stats.gaps, stats.lost) == _expected_gaps(streamer, start_seq)
    assert stats.out_of_order == 0
    assert stats.resyncs == 0
    assert stats.malformed == 0


def test_loss_is_reproducible_with_the_same_seed():
    runs = []
    for _ in range(2):
        with EgmListener() as listener:
            streamer = EgmStreamer(listener.port, _state, FAST_HZ, loss_probability=0.3, seed=11)
            _stream_then_drain(listener, streamer, 0.2)
        runs.append(list(streamer.dropped_seqs))
    common = min(len(r) for r in runs)
    assert common > 10
    assert runs[0][:common] == runs[1][:common]


def test_set_loss_opens_and_closes_one_gap():
    with EgmListener() as listener, EgmStreamer(listener.port, _state, FAST_HZ) as streamer:
        listener.wait_sample(5.0)
        streamer.set_loss(1.0)
        dropped_before = streamer.dropped
        assert _until(lambda: streamer.dropped >= dropped_before + 20)
        streamer.set_loss(0.0)
        assert _until(lambda: listener.stats.gaps == 1)
        stats = listener.stats
    assert stats.gaps == 1
    assert stats.lost == streamer.dropped
    with pytest.raises(ValueError):
        streamer.set_loss(1.5)


def test_malformed_datagrams_are_counted_and_ignored():
    bad = [
        b"",
        b"\xff\xff\xff\xff\xff",
        b"GET / HTTP/1.1\r\n\r\n",
        encode_robot(3, JOINTS[:5]),
        encode_robot(3, (*JOINTS[:5], float("inf"))),
    ]
    with EgmListener() as listener, EgmStreamer(listener.port, _state, FAST_HZ):
        listener.wait_sample(5.0)
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            for data in bad:
                sock.sendto(data, ("127.0.0.1", listener.port))
        assert _until(lambda: listener.stats.malformed == len(bad))
        sample = listener.wait_sample(5.0)
        stats = listener.stats
    assert sample.joints_deg == JOINTS
    assert (stats.gaps, stats.lost, stats.out_of_order, stats.resyncs) == (0, 0, 0, 0)
    assert listener.last_malformed is not None


def test_sequence_wrap_is_seamless():
    start = SEQ_MODULUS - 100
    with EgmListener() as listener:
        streamer = EgmStreamer(listener.port, _state, FAST_HZ, start_seq=start)
        with streamer:
            assert _until(lambda: streamer.sent > 200)
        assert _until(lambda: listener.stats.received == streamer.sent)
        seqs = [s.seq for s in listener.samples_since(0.0)]
        stats = listener.stats
    assert seqs[0] == start
    wrap = seqs.index(SEQ_MODULUS - 1)
    assert seqs[wrap + 1] == 0
    assert seqs == [(start + k) % SEQ_MODULUS for k in range(len(seqs))]
    assert (stats.gaps, stats.lost, stats.out_of_order, stats.resyncs) == (0, 0, 0, 0)


def test_wait_sample_times_out_with_one_line_naming_the_port():
    with EgmListener() as listener, pytest.raises(DeviceTimeout) as info:
        listener.wait_sample(0.2)
    message = str(info.value)
    assert str(listener.port) in message
    assert "\n" not in message


def test_port_in_use_is_a_one_line_device_error():
    with EgmListener() as first, pytest.raises(DeviceError) as info:
        EgmListener(first.port).start()
    assert str(first.port) in str(info.value)
    assert "\n" not in str(info.value)
    with pytest.raises(DeviceError):
        EgmListener(70000).start()


def test_streamer_command_line():
    with EgmListener() as listener:
        proc = subprocess.run(
            [sys.executable, "-m", "drivers.abb.egm", "--port", str(listener.port),
             "--duration-s", "0.3", "--joints-deg", "1,2,3,4,5,6"],
            capture_output=True, text=True, timeout=30,
        )  # fmt: skip
        assert proc.returncode == 0, proc.stderr
        sent = int(proc.stdout.split()[1])
        assert sent > 0
        assert _until(lambda: listener.stats.received == sent)
        assert listener.latest().joints_deg == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0)
    bad = subprocess.run(
        [sys.executable, "-m", "drivers.abb.egm", "--port", "1", "--loss", "2"],
        capture_output=True, text=True, timeout=30,
    )  # fmt: skip
    assert bad.returncode == 2
    assert "--loss" in bad.stderr
    assert "Traceback" not in bad.stderr
