"""The fakes' timing for a flying collection: EGM stamped with the controller's own clock,
an indicator reply that takes an RS485 line's time, the moment a request arrived."""

from __future__ import annotations

import time

import numpy as np
import pytest

from drivers.abb.egm import EgmListener, EgmStreamer
from drivers.indicator import GENERIC_FLOAT32, FakeIndicator, IndicatorClient

pytestmark = pytest.mark.system

XYZ = (374.1, -12.3, 630.0)
CONTROLLER_CLOCK_S = 1.7e9 + 123.456  # not the host's


def test_egm_feedback_carries_the_controller_clock_it_was_sampled_at():
    ticks = iter(np.arange(10_000) * 0.004)
    with EgmListener() as listener, EgmStreamer(
            listener.port, lambda: ((0.0, 10.0, 20.0, 0.0, 45.0, 0.0), XYZ), 500.0,
            clock_fn=lambda: CONTROLLER_CLOCK_S + next(ticks)):
        first = listener.wait_sample(2.0)
        time.sleep(0.05)
        samples = listener.samples_since(first.time_s)
    stamps = np.array([s.robot_time_s for s in samples])
    assert stamps[0] >= CONTROLLER_CLOCK_S and stamps[-1] < CONTROLLER_CLOCK_S + 40.0
    np.testing.assert_allclose(np.diff(stamps), 0.004, atol=1e-6)  # the clock's, not the host's


def test_a_reply_takes_the_line_time_and_the_request_time_is_kept():
    line_s = 0.02
    with FakeIndicator(lambda: 432.1, GENERIC_FLOAT32, line_time_fn=lambda: line_s) as fake, \
            IndicatorClient(fake.device_path, GENERIC_FLOAT32, timeout_s=0.2) as client:
        client.read_length_mm()  # connected, first exchange done
        sent = time.monotonic()
        assert client.read_length_mm() == pytest.approx(432.1, abs=1e-3)
        took = time.monotonic() - sent
        assert took >= line_s
        assert fake.last_request_s is not None and sent <= fake.last_request_s < sent + took


def test_egm_sampled_on_its_grid_whenever_its_thread_runs():
    """With sample_fn the controller samples its 4 ms cycle: the stamps are on the grid and
    each state is the one of its instant, however late the thread sends it."""
    instants: list[float] = []

    def sample(t: float):
        instants.append(t)
        if len(instants) == 5:
            time.sleep(0.03)  # a stall of the sending thread: the grid is kept
        return CONTROLLER_CLOCK_S + t, ((t, 10.0, 20.0, 0.0, 45.0, 0.0), XYZ)

    with EgmListener() as listener, EgmStreamer(listener.port, lambda: None, 250.0,
                                                sample_fn=sample):
        first = listener.wait_sample(2.0)
        time.sleep(0.1)
        samples = listener.samples_since(first.time_s)
    stamps = np.array([s.robot_time_s for s in samples])  # feedBack.time: whole microseconds
    np.testing.assert_allclose(np.diff(stamps), 0.004, atol=2e-6)
    np.testing.assert_allclose([s.joints_deg[0] for s in samples],
                               stamps - CONTROLLER_CLOCK_S, atol=2e-6)


def test_a_line_process_stamps_the_request_and_keeps_the_line_time():
    """With line_process the client's end of the pty is held by a process of its own: the
    request's arrival is stamped between the client's request and reply instants, the
    reply comes no sooner than the line's time after it, and the process ends on stop."""
    line_s = 0.01
    fake = FakeIndicator(lambda: 432.1, GENERIC_FLOAT32, line_time_fn=lambda: line_s,
                         line_process=True).start()
    try:
        line = fake._line
        assert line is not None and line.poll() is None
        with IndicatorClient(fake.device_path, GENERIC_FLOAT32, timeout_s=0.2) as client:
            for _ in range(3):
                reading = client.read_timed()
                assert reading.length_mm == pytest.approx(432.1, abs=1e-3)
                arrived = fake.last_request_s
                assert arrived is not None
                assert reading.request_s <= arrived < reading.reply_s
                assert reading.reply_s - arrived >= line_s
            request_wire, reply_wire = client.read_wire_s()
            baud = GENERIC_FLOAT32.baudrate  # 8N1: 10 bits a byte
            assert request_wire == pytest.approx(8 * 10 / baud)
            assert reply_wire == pytest.approx(9 * 10 / baud)
    finally:
        fake.stop()
    assert line.wait(5) == 0


def test_the_value_read_is_answered_as_the_server_answers_it():
    """The relay answers the read of exactly the value's registers itself (functions 03
    and 04); the server's reads of its registers one by one hold the same."""
    m = GENERIC_FLOAT32
    with FakeIndicator(lambda: 432.1, m) as fake, \
            IndicatorClient(fake.device_path, m, timeout_s=0.2) as client:
        direct = [client.read_registers(m.register, m.register_count, function)
                  for function in (3, 4)]
        served = [client.read_registers(m.register + k, 1, 3)[0]
                  for k in range(m.register_count)]
    assert m.register_count > 1 and direct[0] == direct[1] == served
    assert m.decode(direct[0], 0) == pytest.approx(432.1, abs=1e-3)
