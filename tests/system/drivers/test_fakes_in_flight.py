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
