"""The fake controller's access rules on a clock the test turns: RMMP's pendant answer,
its 10 s lifetime without polls (RWS 1.0 manual 3HAC050973, "Operations on RMMP"), one
master at a time, and the session table's limit and idle timeout."""

from __future__ import annotations

import pytest

from drivers.abb.rws.fake_access import Access
from drivers.abb.rws.fake_faults import Faults, Pendant
from drivers.abb.rws.fake_sessions import Challenge, Sessions
from drivers.abb.rws.fake_wire import HttpError


class Clock:
    def __init__(self) -> None:
        self.now = 100.0

    def __call__(self) -> float:
        return self.now


def _access(pendant: Pendant) -> tuple[Access, Clock]:
    clock = Clock()
    return Access(Faults(pendant), clock=clock), clock


def test_the_pendant_grants_after_its_delay() -> None:
    access, clock = _access(Pendant("grant", 2.0))
    access.request_rmmp("a", "modify")
    assert access.poll_rmmp("a") == "PENDING" and not access.has_rmmp("a")
    clock.now += 2.0
    assert access.poll_rmmp("a") == "GRANTED" and access.has_rmmp("a")
    assert access.rmmp_state("a") == ("modify", True)


def test_a_denied_request_gives_nothing() -> None:
    access, clock = _access(Pendant("deny", 0.5))
    access.request_rmmp("a", "modify")
    clock.now += 1.0
    assert access.poll_rmmp("a") == "DENIED"
    with pytest.raises(HttpError, match="RMMP") as info:
        access.request("a", "MANR")
    assert info.value.status == 403


def test_an_unpolled_request_lapses_after_10_s_a_polled_one_lives() -> None:
    access, clock = _access(Pendant("ignore"))
    access.request_rmmp("a", "modify")
    access.request_rmmp("b", "modify")
    for _ in range(4):
        clock.now += 4.0
        assert access.poll_rmmp("b") == "PENDING"
    assert access.poll_rmmp("a") == "NO SUCH REQUEST"


def test_an_unknown_privilege_is_refused() -> None:
    access, _ = _access(Pendant())
    with pytest.raises(HttpError, match="modify or exec"):
        access.request_rmmp("a", "all")


def test_one_master_at_a_time_and_implicit_writes() -> None:
    access, _ = _access(Pendant())
    access.request("a", "AUTO")
    access.need_write("a", "AUTO")
    with pytest.raises(HttpError, match="held by another") as info:
        access.need_write("b", "AUTO")
    assert info.value.status == 403
    with pytest.raises(HttpError):
        access.request("b", "AUTO")
    access.session_ended("a")
    access.need_write("b", "AUTO")  # free again: taken for the call
    with pytest.raises(HttpError, match="edit mastership"):
        access.need_held("b", "AUTO", "loading a module")


def test_sessions_limit_and_idle_timeout() -> None:
    clock = Clock()
    ended: list[str] = []
    table = Sessions("rw7", "u", "p", max_sessions=2, idle_timeout_s=10.0,
                     on_end=ended.append, clock=clock)
    basic = "Basic dTpw"  # u:p
    assert isinstance(table.authenticate("GET", "/", "", None, []), Challenge)
    cookies: list[str] = []
    first = table.authenticate("GET", "/", "", basic, cookies)
    assert isinstance(first, str) and cookies[0].startswith(f"-http-session-={first};")
    table.authenticate("GET", "/", "", basic, [])
    with pytest.raises(HttpError) as info:
        table.authenticate("GET", "/", "", basic, [])
    assert info.value.status == 503
    clock.now += 5.0
    assert table.authenticate("GET", "/", f"-http-session-={first}", None, []) == first
    clock.now += 6.0  # the second session idle 11 s, the first 6 s
    assert table.count == 1 and len(ended) == 1
    clock.now += 11.0
    assert isinstance(table.authenticate("GET", "/", f"-http-session-={first}", None, []),
                      Challenge)
    assert table.expired == 2 and table.count == 0
