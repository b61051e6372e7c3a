"""RWS 1.0 / 2.0 paths, payload shapes and URL checks (pure functions, no I/O)."""

from __future__ import annotations

import pytest

from drivers.abb.rws import RwsUsageError, default_credentials, infer_rw
from drivers.abb.rws.client import _check_url
from drivers.abb.rws.dialect import dialect_for, symbol_path


def test_default_users() -> None:
    assert default_credentials(6) == ("Default User", "robotics")
    assert default_credentials(7) == ("Admin", "robotics")


def test_rw_version_from_scheme_and_validation() -> None:
    assert infer_rw("https://10.0.0.5") == 7
    assert infer_rw("http://192.168.125.1") == 6
    with pytest.raises(RwsUsageError, match="6 or 7"):
        dialect_for(5)


def test_rw6_paths_and_shapes() -> None:
    d = dialect_for(6)
    assert d.auth == "digest" and d.scheme == "http"
    assert d.query({}) == {"json": "1"}
    assert d.ctrlstate().path == "/rw/panel/ctrlstate"
    assert d.jointtarget().path == "/rw/motionsystem/mechunits/ROB_1/jointtarget"
    rob = d.robtarget()
    assert rob.params == {"coordinate": "Base", "tool": "tool0", "wobj": "wobj0"}
    write = d.write_symbol("T_ROB1", "StationMove", "sm_req_seq", "3")
    assert write.method == "POST"
    assert write.path == "/rw/rapid/symbol/data/RAPID/T_ROB1/StationMove/sm_req_seq"
    assert write.params == {"action": "set"} and write.form == {"value": "3"}
    start = d.start()
    assert (start.path, start.params) == ("/rw/rapid/execution", {"action": "start"})
    assert start.form is not None and start.form["regain"] == "continue"
    doc = {"_embedded": {"_state": [{"_type": "pnl-ctrlstate", "ctrlstate": "motoron"}]}}
    assert d.states(doc)[0]["ctrlstate"] == "motoron"
    err = {"_embedded": {"_type": "status", "status": {"code": -1073445859, "msg": "not found"}}}
    assert d.error(err) == (-1073445859, "not found")


def test_rw7_paths_and_shapes() -> None:
    d = dialect_for(7)
    assert d.auth == "basic" and d.scheme == "https"
    assert d.headers()["Accept"] == "application/hal+json;v=2.0"
    assert d.form_content_type() == "application/x-www-form-urlencoded;v=2.0"
    assert d.query({"a": "b"}) == {"a": "b"}
    assert d.ctrlstate().path == "/rw/panel/ctrl-state"
    read = d.read_symbol("T_ROB1", "StationMove", "sm_ack_seq")
    assert read.path == "/rw/rapid/symbol/RAPID/T_ROB1/StationMove/sm_ack_seq/data"
    write = d.write_symbol("T_ROB1", "StationMove", "sm_ack_seq", "1")
    assert write.params == {"mastership": "implicit"}
    assert d.start().path == "/rw/rapid/execution/start"
    assert d.stop().path == "/rw/rapid/execution/stop"
    assert d.states({"state": [{"opmode": "AUTO"}]}) == [{"opmode": "AUTO"}]
    assert d.error({"status": {"code": "-5", "msg": " busy "}}) == (-5, "busy")
    assert d.error("not json") == (None, "")


@pytest.mark.parametrize("bad", ["", "1abc", "a/b", "sm seq", "x%2F"])
def test_symbol_names_must_be_rapid_identifiers(bad: str) -> None:
    with pytest.raises(RwsUsageError, match="RAPID identifier"):
        symbol_path("T_ROB1", "StationMove", bad)


def test_url_normalisation() -> None:
    assert _check_url("http://192.168.125.1") == "http://192.168.125.1"
    assert _check_url(" https://127.0.0.1:8443/ ") == "https://127.0.0.1:8443"


@pytest.mark.parametrize(
    ("url", "match"),
    [
        ("192.168.125.1", "http://HOST"),
        ("ftp://host", "scheme 'ftp'"),
        ("http://user:secret@host", "must not contain a user or password"),
        ("http://host/rw/panel", "controller root"),
    ],
)
def test_bad_urls(url: str, match: str) -> None:
    with pytest.raises(RwsUsageError, match=match) as info:
        _check_url(url)
    assert "secret" not in str(info.value)
