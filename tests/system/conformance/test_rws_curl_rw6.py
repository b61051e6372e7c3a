"""curl against the fake RobotWare 6 controller (RWS 1.0): Digest, XHTML by default and
JSON with json=1, RMMP and mastership in manual mode, the session limit and idle timeout,
and the file service. Rules from the RWS 1.0 manual 3HAC050973 (sections named inline).
"""

from __future__ import annotations

import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from drivers.abb import rapid
from drivers.abb.rws.fake import FakeController
from tests.system.conformance.conftest import robot_state
from tests.system.conformance.curl import curl, needs_curl

pytestmark = [pytest.mark.system, needs_curl]

DIGEST = ["--digest", "-u", "Default User:robotics"]
XHTML_NS = "{http://www.w3.org/1999/xhtml}"
SYMBOL = f"/rw/rapid/symbol/data/RAPID/{rapid.TASK}/{rapid.MODULE}/{rapid.REQ_SEQ}"


def test_xhtml_is_the_default(rw6: FakeController, tmp_path: Path) -> None:
    """"Common URL parameters": json=1 returns JSON "instead as the default XML format"."""
    got = curl(tmp_path, rw6.url + "/rw/panel/ctrlstate", *DIGEST)
    assert got.status == 200 and got.headers["content-type"].startswith("application/xhtml+xml")
    page = ET.fromstring(got.body)
    item = page.find(f".//{XHTML_NS}li[@class='pnl-ctrlstate']")
    assert item is not None
    assert item.find(f"{XHTML_NS}span[@class='ctrlstate']").text == "motoron"


def test_json_with_json_1(rw6: FakeController, tmp_path: Path) -> None:
    got = curl(tmp_path, rw6.url + "/rw/panel/ctrlstate?json=1", *DIGEST)
    assert got.status == 200 and got.headers["content-type"] == "application/json"
    assert got.json()["_embedded"]["_state"][0]["ctrlstate"] == "motoron"


def test_wrong_password_gets_a_digest_challenge(rw6: FakeController, tmp_path: Path) -> None:
    got = curl(tmp_path, rw6.url + "/rw/panel/ctrlstate?json=1", "--digest", "-u",
               "Default User:wrong")
    assert got.status == 401 and got.headers["www-authenticate"].startswith("Digest ")


def _poll(tmp: Path, url: str, jar: list[str]) -> str:
    deadline = time.monotonic() + 3.0
    while True:
        got = curl(tmp, url + "/users/rmmp/poll?json=1", *jar)
        state = got.json()["_embedded"]["_state"][0]
        assert got.status == 200 and state["_type"] == "user-rmmp-poll"
        if state["status"] != "PENDING" or time.monotonic() > deadline:
            return str(state["status"])
        time.sleep(0.05)


def test_manual_mode_wants_rmmp_before_mastership(rw6: FakeController, tmp_path: Path) -> None:
    """"Mastership request": "In manual mode, mastership can be gained after getting
    RMMP"; "Request RMMP": ACCEPTED(202); "Cancel held or requested RMMP": 204.

    The session is opened once with Digest; later requests ride on its cookie (curl
    sends a Digest POST's body only after a challenge, which a live session never gets)."""
    rw6.set_operation_mode("MANR")
    jar = ["-c", str(tmp_path / "jar"), "-b", str(tmp_path / "jar")]
    url = rw6.url
    assert curl(tmp_path, url + "/rw/panel/opmode?json=1", *DIGEST, *jar).status == 200
    assert curl(tmp_path, url + "/rw/mastership?action=request&json=1", *jar,
                "-X", "POST").status == 403
    assert curl(tmp_path, url + SYMBOL + "?action=set&json=1", *jar,
                "-d", "value=5").status == 403
    assert curl(tmp_path, url + "/users/rmmp?json=1", *jar,
                "-d", "privilege=modify").status == 202
    assert _poll(tmp_path, url, jar) == "GRANTED"
    assert curl(tmp_path, url + "/rw/mastership?action=request&json=1", *jar,
                "-X", "POST").status == 204
    assert curl(tmp_path, url + SYMBOL + "?action=set&json=1", *jar,
                "-d", "value=5").status == 204
    assert rw6.rapid_value(rapid.REQ_SEQ) == "5"
    assert curl(tmp_path, url + "/users/rmmp?action=cancel&json=1", *jar,
                "-X", "POST").status == 204
    assert _poll(tmp_path, url, jar) == "NO SUCH REQUEST"


def test_sessions_are_limited_and_time_out(tmp_path: Path) -> None:
    """Each cookie-less login opens a session; a full table answers 503 until an idle
    session times out."""
    with FakeController("rw6", robot_state, max_sessions=2, idle_timeout_s=0.5) as fake:
        url = fake.url + "/rw/panel/opmode?json=1"
        assert [curl(tmp_path, url, *DIGEST).status for _ in range(3)] == [200, 200, 503]
        time.sleep(0.6)
        assert curl(tmp_path, url, *DIGEST).status == 200
        assert fake.stats.sessions_expired == 2


def test_file_service(rw6: FakeController, tmp_path: Path) -> None:
    """"File service": PUT creates (201) or replaces (200), GET returns the bytes, GET of
    a directory lists it."""
    source = tmp_path / "Compensated.mod"
    source.write_bytes(b"MODULE Compensated\nENDMODULE\n")
    url = rw6.url + "/fileservice/$HOME/Compensated.mod"
    assert curl(tmp_path, url, *DIGEST, "-T", str(source)).status == 201
    assert curl(tmp_path, url, *DIGEST, "-T", str(source)).status == 200
    got = curl(tmp_path, url, *DIGEST)
    assert got.status == 200 and got.body == source.read_bytes()
    listing = curl(tmp_path, rw6.url + "/fileservice/$HOME?json=1", *DIGEST).json()
    files = listing["_embedded"]["_state"]
    assert [(f["_type"], f["_title"], f["fs-size"]) for f in files] == [
        ("fs-file", "Compensated.mod", str(len(source.read_bytes())))]
    assert curl(tmp_path, rw6.url + "/fileservice/$HOME/Other.mod", *DIGEST).status == 404
