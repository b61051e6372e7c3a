"""`station collect --flying SECONDS --sim` through the real drivers: the virtual cell's
robot flies the path in real time (StationMove over RWS), EGM streams it at 250 Hz with the
controller's clock off the host's, the fake indicator answers over a pty with an RS485
line's timing and a lagging drum; `station identify FILE` then finds the clocks' offset.

The virtual cell runs in a process of its own. The flight is short (a 6 s path, 4
waypoints, about 8 s of wall time) and shares the machine with the rest of the suite, so
the bounds are loose: the identified offset within `OFFSET_BOUND_MS` of the cell's truth
shows that the controller's clock and the host's monotonic one are on one scale (a
mistake there is seconds or decades off), not the accuracy a 60 s flight reaches."""

from __future__ import annotations

import json

import h5py
import numpy as np
import pytest

from station.cli import main
from station.sim.flight_timing import draw_timing

pytestmark = pytest.mark.system

SEED = 0
OFFSET_BOUND_MS = 25.0


def test_a_flight_through_the_fakes_is_stored_raw_and_identified(tmp_path, capsys):
    out = tmp_path / "flying.h5"
    code = main(["collect", "--flying", "6", "--sim", "--seed", str(SEED), "--out", str(out)])
    printed = capsys.readouterr()
    assert code == 0, printed.err[-2000:]
    assert "identify it with: station identify" in printed.out
    with h5py.File(out, "r") as f:
        assert f.attrs["complete"] == 1 and f.attrs["egm_clock"] == "controller"
        egm_t = np.asarray(f["egm/time_s"])
        readings_t = np.asarray(f["indicator/time_s"])
        assert f["egm/time_s"].attrs["clock"] == "controller"
        assert f["indicator/time_s"].attrs["clock"] == "host"
        estimate_s = float(f.attrs["clock_offset_estimate_s"])
    assert egm_t.size > 500 and readings_t.size > 50
    assert np.all(np.diff(egm_t) > 0) and np.all(np.diff(readings_t) > 0)
    # the controller's clock runs its offset ahead of the host's monotonic one
    assert abs(estimate_s * 1e3 - draw_timing(SEED).offset_ms) < OFFSET_BOUND_MS
    assert f"runs {draw_timing(SEED).offset_ms:.3f} ms ahead" in printed.out
    assert b"truth" not in out.read_bytes()

    cal = tmp_path / "cal.json"
    code = main(["identify", str(out), "--terms", "none", "--cv", "0", "--out", str(cal)])
    assert code == 0, capsys.readouterr().err[-2000:]
    timing = json.loads(cal.read_text())["timing"]
    expected_ms = draw_timing(SEED).offset_ms
    assert abs(timing["offset_ms"] - expected_ms) < OFFSET_BOUND_MS, (timing, expected_ms)
    assert timing["readings_used"] > 50 and timing["egm_clock"] == "controller"


@pytest.mark.parametrize("extra, message", [
    (["--plan", "p.csv"], "--flying takes no --plan"),
    (["--resume"], "no flying collection to resume"),
    (["--time-scale", "0.1"], "--flying takes no --time-scale"),
    (["--faults", "crc=0.1"], "--flying takes no --faults"),
])
def test_flying_collect_refuses_what_it_cannot_take(tmp_path, capsys, extra, message):
    code = main(["collect", "--flying", "6", "--sim", "--out", str(tmp_path / "f.h5"), *extra])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
