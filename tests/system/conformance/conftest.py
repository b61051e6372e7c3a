"""Fixtures of the conformance suite: the fakes as third-party clients meet them.

Each fake runs as the station runs it (the indicator on a pty pair, the controllers on
loopback HTTP and HTTPS); the examiners are clients the station did not write:
minimalmodbus and mbpoll (libmodbus) for the indicator, abb-robot-client and curl for the
controllers.
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from drivers.abb.rws.fake import FakeController, Pendant
from drivers.indicator.fake import FakeIndicator
from drivers.indicator.registermap import GENERIC_FLOAT32

LENGTH_MM = 1234.5  # exact in float32
JOINTS = [10.0, -20.0, 30.0, -40.0, 50.0, -60.0]
FLANGE = [374.0, 0.0, 630.0]


def robot_state() -> tuple[list[float], list[float]]:
    return JOINTS, FLANGE


@pytest.fixture()
def indicator() -> Iterator[FakeIndicator]:
    with FakeIndicator(lambda: LENGTH_MM, GENERIC_FLOAT32) as fake:
        yield fake


@pytest.fixture()
def rw6() -> Iterator[FakeController]:
    with FakeController("rw6", robot_state, pendant=Pendant("grant", 0.05)) as fake:
        yield fake


@pytest.fixture()
def rw7() -> Iterator[FakeController]:
    with FakeController("rw7", robot_state, pendant=Pendant("grant", 0.05)) as fake:
        yield fake
