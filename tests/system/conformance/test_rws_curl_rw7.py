"""curl against the fake RobotWare 7 controller (RWS 2.0): Basic over TLS (the fake's CA),
hal+json with its media-type rules, mastership between two sessions, and the FlexPendant
holding edit mastership in manual mode until it grants RMMP.
"""

from __future__ import annotations

import time
from pathlib import Path

import pytest

from drivers.abb import rapid
from drivers.abb.rws.fake import FakeController
from tests.system.conformance.curl import Answer, curl, needs_curl

pytestmark = [pytest.mark.system, needs_curl]

HAL = "application/hal+json;v=2.0"
FORM = "application/x-www-form-urlencoded;v=2.0"
SYMBOL = f"/rw/rapid/symbol/RAPID/{rapid.TASK}/{rapid.MODULE}/{rapid.REQ_SEQ}/data"


def _rw7(fake: FakeController, tmp: Path, path: str, *args: str, jar: str = "a",
         post: str | None = None) -> Answer:
    cookies = str(tmp / f"jar-{jar}")
    extra = ["-H", f"Content-Type: {FORM}", "--data-raw", post] if post is not None else []
    return curl(tmp, fake.url + path, "--cacert", str(fake.ca_file), "-u", "Admin:robotics",
                "-H", f"Accept: {HAL}", "-c", cookies, "-b", cookies, *extra, *args)


def test_basic_over_tls_and_hal_json(rw7: FakeController, tmp_path: Path) -> None:
    got = _rw7(rw7, tmp_path, "/rw/panel/ctrl-state")
    assert got.status == 200 and got.headers["content-type"] == HAL
    assert got.json()["state"][0]["ctrlstate"] == "motoron"
    refused = curl(tmp_path, rw7.url + "/rw/panel/ctrl-state", "--cacert", str(rw7.ca_file))
    assert refused.status == 401 and refused.headers["www-authenticate"].startswith("Basic ")


def test_media_types(rw7: FakeController, tmp_path: Path) -> None:
    plain = curl(tmp_path, rw7.url + "/rw/panel/opmode", "--cacert", str(rw7.ca_file),
                 "-u", "Admin:robotics")
    assert plain.status == 406
    untyped = curl(tmp_path, rw7.url + SYMBOL + "?mastership=implicit", "--cacert",
                   str(rw7.ca_file), "-u", "Admin:robotics", "-H", f"Accept: {HAL}",
                   "-d", "value=1")
    assert untyped.status == 415


def test_mastership_between_two_sessions(rw7: FakeController, tmp_path: Path) -> None:
    assert _rw7(rw7, tmp_path, "/rw/mastership/edit/request", post="").status == 204
    other = _rw7(rw7, tmp_path, SYMBOL + "?mastership=implicit", jar="b", post="value=3")
    assert other.status == 403 and "mastership" in other.json()["status"]["msg"]
    assert _rw7(rw7, tmp_path, SYMBOL, post="value=3").status == 204  # the holder writes
    assert _rw7(rw7, tmp_path, "/rw/mastership/edit/release", post="").status == 204
    assert _rw7(rw7, tmp_path, SYMBOL + "?mastership=implicit", jar="b",
                post="value=4").status == 204
    assert rw7.rapid_value(rapid.REQ_SEQ) == "4"


def test_the_flexpendant_holds_edit_mastership_in_manual_mode(
        rw7: FakeController, tmp_path: Path) -> None:
    module = tmp_path / "Compensated.mod"
    module.write_bytes(b"MODULE Compensated\nENDMODULE\n")
    rw7.set_operation_mode("MANR")
    rw7.set_rapid_running(False)
    put = _rw7(rw7, tmp_path, "/fileservice/$HOME/Compensated.mod", "-T", str(module))
    assert put.status == 201
    load = f"/rw/rapid/tasks/{rapid.TASK}/loadmod?mastership=implicit"
    form = "modulepath=$HOME/Compensated.mod&replace=true"
    refused = _rw7(rw7, tmp_path, load, post=form)
    assert refused.status == 403 and "RMMP" in refused.json()["status"]["msg"]
    assert _rw7(rw7, tmp_path, "/users/rmmp", post="privilege=modify").status == 202
    deadline = time.monotonic() + 3.0
    while (status := _rw7(rw7, tmp_path, "/users/rmmp/poll").json()["state"][0]["status"]
           ) == "PENDING" and time.monotonic() < deadline:
        time.sleep(0.05)
    assert status == "GRANTED"
    assert _rw7(rw7, tmp_path, load, post=form).status == 204
    assert rw7.modules(rapid.TASK) == [rapid.MODULE, "Compensated"]
