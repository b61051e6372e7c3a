"""The robot's history as the run layer gives it (`station.run.history`): newest first,
the current calibration, the drift trend, rollback refused for a check or another robot."""

from __future__ import annotations

import dataclasses

import pytest

from station.config.cell import load_config
from station.errors import StationError
from station.registry import Registry, resolve
from station.run.history import make_current, robot_history
from tests.system.registry.registry_writer import entry, files

pytestmark = pytest.mark.system


def record(url: str, serial: str, kind: str, verdict: str, rmse: float) -> int:
    row = dict(entry("h", 0), robot_serial=serial, kind=kind, verdict=verdict, rmse_mm=rmse)
    if kind == "check":
        row["certificate_id"] = None
    with Registry.open(resolve(url)) as registry:
        return registry.record(row, files(0))


def test_history_newest_first_with_current_and_trend(tmp_path):
    url = str(tmp_path / "reg.sqlite")
    cell = load_config(None)
    cell = dataclasses.replace(cell, identity=dataclasses.replace(cell.identity,
                                                                  robot_serial="r-1"))
    first = record(url, "r-1", "certificate", "PASS", 0.02)
    record(url, "r-1", "check", "ok", 0.03)
    second = record(url, "r-1", "certificate", "INCOMPLETE", 0.02)
    record(url, "r-1", "check", "recalibrate", 0.2)
    other = record(url, "r-2", "certificate", "PASS", 0.01)

    history = robot_history(cell, url)
    assert [e["id"] for e in history.entries] == [4, 3, 2, 1]  # newest first, r-1 only
    assert history.current["id"] == first  # the latest PASS, nothing chosen yet
    assert history.trend_mm() == [0.03, 0.2]  # the checks, oldest first

    make_current(cell, second, url)
    history = robot_history(cell, url)
    assert history.current["id"] == second
    assert [e["id"] for e in history.entries if e["current"]] == [second]

    with pytest.raises(StationError, match="not a certificate"):
        make_current(cell, 2, url)
    with pytest.raises(StationError, match="robot r-2"):
        make_current(cell, other, url)
