"""The live spread of the cable length is of the readings since the robot stopped."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from station.tui.screens.collect import still_spread_mm


def test_the_moves_readings_are_left_out():
    moving = [SimpleNamespace(length_mm=v) for v in (500.0, 700.0, 900.0)]  # 200 mm apart
    still = [SimpleNamespace(length_mm=v) for v in (1000.01, 1000.0, 999.99, 1000.0)]
    readings = moving + still
    assert still_spread_mm(readings, moving[-1], 10) == pytest.approx(
        round(float(np.std([r.length_mm for r in still], ddof=1)), 4))
    assert still_spread_mm(readings, still[-1], 10) is None  # nothing since: no figure yet
    assert still_spread_mm(readings, None, 10) > 100  # no stop seen: every reading counts
