"""Pure parts of the operator TUI: the residual text plot, durations, the joint table,
session naming and the recent list, device hints, and riding out a device outage."""

from __future__ import annotations

import json
import math
import os

import numpy as np
import pytest

from drivers.errors import DeviceError, DeviceTimeout, ProtocolError
from drivers.indicator import GENERIC_FLOAT32
from station.collect.outage import DeviceOutage, HoldingSource, is_outage
from station.collect.sources import LengthReading
from station.tui.devices import indicator_hint, rws_hint
from station.tui.sessions import new_session_path, recent_sessions, remember, remembered
from station.tui.widgets.collect_status import format_duration, joints_table
from station.tui.widgets.residual_bars import bin_extremes, nice_scale, render_bars

# -- residual bars -------------------------------------------------------------------------------

def test_bins_keep_the_largest_magnitude():
    values = [0.1, -0.9, 0.2, 0.3, 0.05, -0.04, 2.0]
    assert bin_extremes(values, 10) == values  # fewer poses than columns: one each
    binned = bin_extremes(values, 3)
    assert len(binned) == 3
    assert -0.9 in binned and 2.0 in binned  # an outlier never disappears in a bin


@pytest.mark.parametrize(("max_abs", "scale"), [(0.0, 0.01), (0.003, 0.01), (0.12, 0.2),
                                                (0.5, 0.5), (0.51, 1.0), (1.7, 2.0), (42, 50)])
def test_nice_scale(max_abs, scale):
    assert nice_scale(max_abs) == pytest.approx(scale)


def test_bars_are_signed_around_the_middle():
    rows = render_bars([1.0, -1.0, 0.5, 0.0], width=10, height=4, scale_mm=1.0)
    assert len(rows) == 4 and all(len(r) == 4 for r in rows)
    column = lambda c: "".join(r[c] for r in rows)  # noqa: E731
    assert column(0) == "██  "  # full scale up: both upper rows
    assert column(1) == "  ██"  # full scale down: both lower rows
    assert column(2) == " █  "  # half scale up: the row above the zero line
    assert column(3) == "    "


def test_bars_clip_at_the_scale_and_mark_nan():
    rows = render_bars([5.0, math.nan], width=4, height=2, scale_mm=1.0)
    assert rows[0][0] == "█" and rows[1][0] == " "
    assert "?" in rows[0][1] + rows[1][1]


# -- collection screen text ----------------------------------------------------------------------

@pytest.mark.parametrize(("seconds", "text"), [(None, "estimating"), (math.nan, "estimating"),
                                               (4.4, "4 s"), (125, "2 min 05 s"),
                                               (7260, "2 h 01 min"), (-3, "0 s")])
def test_format_duration(seconds, text):
    assert format_duration(seconds) == text


def test_joints_table_rows():
    target = np.array([1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    text = joints_table(target, target + 0.01)
    lines = text.splitlines()
    assert len(lines) == 4
    assert "target" in lines[1] and "6.000" in lines[1]
    assert "0.010" in lines[3]
    assert joints_table(None, None).count("-") >= 18


# -- sessions ------------------------------------------------------------------------------------

def test_new_session_path_never_reuses_a_name(tmp_path):
    first = new_session_path(tmp_path, "IRB 120 cell", "120-50/3412", "20261212-1403")
    assert first.name == "20261212-1403_irb-120-cell_120-50-3412.h5"
    first.write_bytes(b"")
    second = new_session_path(tmp_path, "IRB 120 cell", "120-50/3412", "20261212-1403")
    assert second.name == "20261212-1403_irb-120-cell_120-50-3412-2.h5"
    assert new_session_path(tmp_path, "", "", "s").name == "s_cell.h5"


def test_recent_list_merges_directory_and_remembered(tmp_path):
    sessions, state = tmp_path / "sessions", tmp_path / "state"
    sessions.mkdir()
    old, new = sessions / "a.h5", sessions / "b.h5"
    elsewhere = tmp_path / "elsewhere.hdf5"
    for i, p in enumerate((old, new, elsewhere)):
        p.write_bytes(b"")
        os.utime(p, (1e9 + i, 1e9 + i))
    (sessions / "notes.txt").write_text("x")
    (sessions / ".partial.h5").write_bytes(b"")
    remember(state, elsewhere)
    remember(state, new)
    remember(state, tmp_path / "gone.h5")
    assert remembered(state)[0].name == "gone.h5"
    assert [p.name for p in recent_sessions(sessions, state)] == ["elsewhere.hdf5", "b.h5", "a.h5"]


def test_a_broken_recent_file_is_an_empty_list(tmp_path):
    (tmp_path / "recent.json").write_text("{not json")
    assert remembered(tmp_path) == []
    remember(tmp_path, tmp_path / "x.h5")  # and is replaced
    assert json.loads((tmp_path / "recent.json").read_text())["sessions"][0].endswith("x.h5")


# -- device hints --------------------------------------------------------------------------------

def test_indicator_hints_name_the_line_settings():
    m = GENERIC_FLOAT32
    timeout = indicator_hint(DeviceTimeout("no reply"), "/dev/ttyUSB0", m)
    assert timeout.startswith(f"no reply from /dev/ttyUSB0 at {m.baudrate} 8N1 unit 1")
    assert "RS485 wiring" in timeout and "unit id" in timeout
    missing = indicator_hint(DeviceError("/dev/ttyUSB9: cannot open serial port: gone"),
                             "/dev/ttyUSB9", m)
    assert "USB-RS485 adapter" in missing
    refused = indicator_hint(ProtocolError("exception reply: illegal data address"),
                             "/dev/ttyUSB0", m)
    assert "register map" in refused and f"register {m.register}" in refused


def test_rws_hints():
    from drivers.abb.rws import RapidNotRunning, RwsAuthError, RwsConnectionError

    assert "Ethernet cable" in rws_hint(RwsConnectionError("refused"), "http://x", "PW")
    assert "PW" in rws_hint(RwsAuthError("401"), "http://x", "PW")
    assert "PP to main" in rws_hint(RapidNotRunning("stopped"), "http://x", "PW")


# -- outages -------------------------------------------------------------------------------------

def test_outage_or_not():
    from drivers.abb.rws import RapidMoveTimeout, RwsConnectionError

    assert is_outage(DeviceTimeout("no reply within 0.05 s"))
    assert is_outage(RwsConnectionError("refused"))
    assert is_outage(DeviceError("/dev/x: serial port failed: EIO"))
    assert not is_outage(ProtocolError("bad CRC after 4 attempts"))
    assert not is_outage(RapidMoveTimeout("did not arrive"))


class Flaky:
    """A length source whose device is out for the first `out` reads."""

    def __init__(self, out: int, error: Exception) -> None:
        self.out = out
        self.error = error
        self.calls = 0

    def read_length(self) -> LengthReading:
        self.calls += 1
        if self.calls <= self.out:
            raise self.error
        return LengthReading(float(self.calls), 500.0 + self.calls)


def test_holding_source_waits_out_an_outage_and_marks_the_reading():
    device = Flaky(out=3, error=DeviceTimeout("no reply"))
    told, back, seen = [], [], []
    source = HoldingSource(device.read_length, "indicator", on_outage=told.append,
                           on_back=back.append, retry_s=0.0, on_reading=seen.append)
    reading = source.read_length()
    assert device.calls == 4 and reading.length_mm == 504.0
    assert reading.faulted and "outage" in reading.fault  # never used by the procedure
    assert told == ["indicator: no reply"] and len(back) == 1 and source.outages == 1
    assert source.read_length().faulted is False  # the next one is an ordinary reading
    assert [r.length_mm for r in seen] == [504.0, 505.0]


def test_holding_source_gives_up_when_stopping_and_passes_other_errors():
    stopping = {"now": False}
    device = Flaky(out=10**6, error=DeviceTimeout("no reply"))
    source = HoldingSource(device.read_length, "indicator", retry_s=0.0,
                           stopping=lambda: device.calls > 5)
    with pytest.raises(DeviceTimeout):
        source.read_length()
    assert device.calls == 6
    bad = HoldingSource(Flaky(1, ProtocolError("bad CRC")).read_length, "indicator",
                        stopping=lambda: stopping["now"])
    with pytest.raises(ProtocolError):
        bad.read_length()


def test_holding_source_gives_up_after_max_outage_then_fails_fast_until_back():
    device = Flaky(out=30, error=DeviceTimeout("no reply"))
    told, back = [], []
    source = HoldingSource(device.read_length, "indicator", on_outage=told.append,
                           on_back=back.append, retry_s=0.001, max_outage_s=0.01)
    with pytest.raises(DeviceOutage, match="max_outage_s 0.01"):
        source.read_length()
    calls = device.calls
    with pytest.raises(DeviceTimeout):  # still out: as unwrapped, at once
        source.read_length()
    assert device.calls == calls + 1 and told == ["indicator: no reply"] and back == []
    device.out = 0  # it answers again: reported once, the first reading not used
    assert source.read_length().faulted and len(back) == 1
    assert not source.read_length().faulted


# -- the collection screen's dispatch ------------------------------------------------------------

def test_every_collection_event_has_a_method_on_the_collection_screen():
    """A payload type added to the procedure without a method to show it fails here, not
    with a KeyError in front of the operator."""
    from station.collect.events import PAYLOADS
    from station.tui.screens.collect import CollectScreen

    assert set(CollectScreen.SHOW) == set(PAYLOADS.values())
    for payload, show in CollectScreen.SHOW.items():
        assert show.__name__ == f"show_{payload.KIND.value}", payload


def test_the_identify_screen_answers_the_footer_before_its_tabs_exist():
    """The footer asks check_action while the screen is being composed (seen under load:
    a NoMatches there took the app down and the next key was lost)."""
    from station.tui.screens.identify import IdentifyScreen

    screen = IdentifyScreen()
    assert screen.check_action("run", ()) is True
    assert screen.check_action("page", (1,)) is True


def test_paths_are_shown_from_the_working_folder_or_home(tmp_path, monkeypatch):
    """The history's registry as the operator reads it: relative to the working folder
    (where the sessions are), else under ~, else whole; a URL as it is."""
    from station.tui.sessions import shown_path

    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert shown_path(str(tmp_path / "work" / "registry.sqlite")) == "registry.sqlite"
    assert shown_path(str(tmp_path / "home" / ".local/r.sqlite")) == "~/.local/r.sqlite"
    assert shown_path("/elsewhere/r.sqlite") == "/elsewhere/r.sqlite"
    assert shown_path("postgresql://db/station") == "postgresql://db/station"
