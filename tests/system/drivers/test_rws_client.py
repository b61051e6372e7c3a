"""RwsClient against the fake controller over real loopback TCP (RW6 Digest) and TLS (RW7).

Covers reads, RAPID data, start/stop, the session cookie, re-authentication after the
controller forgets the session, 503 retries, error mapping, TLS verification, and that
the password never reaches logs or exception text.
"""

from __future__ import annotations

import base64
import logging
import socket
from collections.abc import Iterator
from pathlib import Path

import httpx
import pytest

from drivers.abb import rws
from drivers.abb.rws.fake import FakeController
from drivers.abb.tls import make_tls_files

pytestmark = pytest.mark.system

PASSWORD = "Zq9-unique-Pa55word"
JOINTS = [10.5, -20.25, 30.125, -40.0, 50.0, -60.0]
FLANGE = [374.123456789, -12.5, 630.0]


def _state() -> tuple[list[float], list[float]]:
    return JOINTS, FLANGE


@pytest.fixture(params=["rw6", "rw7"])
def fake(request: pytest.FixtureRequest) -> Iterator[FakeController]:
    with FakeController(request.param, _state, user="station", password=PASSWORD) as f:
        yield f


def _connect(fake: FakeController, **kw: object) -> rws.RwsClient:
    kw.setdefault("password", PASSWORD)
    kw.setdefault("user", "station")
    if fake.dialect == "rw7":
        kw.setdefault("verify_tls", fake.ca_file)
    kw.setdefault("retry_delay_s", 0.01)
    return rws.connect(fake.url, **kw)  # type: ignore[arg-type]


def test_reads_joints_flange_and_state(fake: FakeController) -> None:
    with _connect(fake) as robot:
        assert robot.rw == (6 if fake.dialect == "rw6" else 7)
        assert robot.joints_deg() == tuple(JOINTS)
        assert robot.cartesian_mm() == tuple(FLANGE)
        assert robot.controller_state() == "motoron"
        assert robot.operation_mode() == "AUTO"
        assert robot.rapid_running() is True
        fake.set_controller_state("guardstop")
        fake.set_operation_mode("MANR")
        assert robot.controller_state() == "guardstop"
        assert robot.operation_mode() == "MANR"


def test_rapid_data_write_then_read(fake: FakeController) -> None:
    fake.set_rapid_value("counter", "0", "num", module="Calib")
    fake.set_rapid_value("label", '""', "string", module="Calib")
    with _connect(fake) as robot:
        robot.write_rapid("T_ROB1", "Calib", "counter", "42")
        robot.write_rapid("T_ROB1", "Calib", "label", '"pose 7"')
        assert robot.read_rapid("T_ROB1", "Calib", "counter") == "42"
        assert robot.read_rapid("T_ROB1", "Calib", "label") == '"pose 7"'
        assert fake.rapid_value("counter", module="Calib") == "42"


def test_rapid_errors_are_one_line(fake: FakeController) -> None:
    with _connect(fake) as robot:
        with pytest.raises(rws.RwsHttpError, match="no RAPID symbol") as info:
            robot.read_rapid("T_ROB1", "StationMove", "nosuchvar")
        assert info.value.status == 400 and "\n" not in str(info.value)
        with pytest.raises(rws.RwsHttpError, match="bad num value"):
            robot.write_rapid("T_ROB1", "StationMove", "sm_req_seq", "abc")
        with pytest.raises(rws.RwsUsageError, match="RAPID identifier"):
            robot.read_rapid("T_ROB1", "Station Move", "x")


def test_start_and_stop_rapid(fake: FakeController) -> None:
    with _connect(fake) as robot:
        robot.stop_rapid()
        assert robot.rapid_running() is False and fake.rapid_running is False
        robot.start_rapid()
        assert robot.rapid_running() is True
        robot.stop_rapid()
        fake.set_controller_state("motoroff")
        with pytest.raises(rws.RwsHttpError, match="motors are off"):
            robot.start_rapid()


def test_one_session_cookie_for_many_requests_and_logout(fake: FakeController) -> None:
    robot = _connect(fake)
    for _ in range(10):
        robot.joints_deg()
    assert fake.stats.sessions_created == 1
    assert fake.stats.logins == 1  # credentials checked once; the cookie carries the rest
    assert fake.session_count == 1
    robot.close()
    assert fake.session_count == 0 and fake.stats.logouts == 1


def test_reauthenticates_when_the_session_expires(fake: FakeController) -> None:
    with _connect(fake) as robot:
        robot.joints_deg()
        challenges = fake.stats.challenges
        fake.expire_sessions()
        assert robot.joints_deg() == tuple(JOINTS)
        assert fake.stats.challenges == challenges + 1  # the controller said 401 ...
        assert fake.stats.sessions_created == 2  # ... and the client logged in again
        fake.expire_sessions()
        robot.write_rapid("T_ROB1", "StationMove", "sm_status", "0")  # POST re-auths too
        assert fake.stats.sessions_created == 3


def test_503_is_retried(fake: FakeController) -> None:
    with _connect(fake, retries_503=3) as robot:
        fake.inject_status(503, count=2)
        assert robot.cartesian_mm() == tuple(FLANGE)
        assert fake.stats.injected == 2


def test_503_gives_up_after_the_configured_retries(fake: FakeController) -> None:
    with _connect(fake, retries_503=1) as robot:
        fake.inject_status(503, count=2)
        with pytest.raises(rws.RwsUnavailable, match="503 Service Unavailable 2 time") as info:
            robot.joints_deg()
        assert isinstance(info.value, rws.RwsHttpError) and info.value.status == 503
        assert robot.joints_deg() == tuple(JOINTS)  # the controller recovered


def test_other_server_errors_are_not_retried(fake: FakeController) -> None:
    with _connect(fake) as robot:
        fake.inject_status(500, count=1)
        with pytest.raises(rws.RwsHttpError, match="HTTP 500") as info:
            robot.rapid_running()
        assert "injected fault" in str(info.value) and fake.stats.injected == 1


def test_session_limit_answers_503(fake: FakeController) -> None:
    fake.max_sessions = 1
    first = _connect(fake)
    with pytest.raises(rws.RwsUnavailable, match="503"):
        _connect(fake, retries_503=0)
    first.close()
    with _connect(fake) as second:
        assert second.joints_deg() == tuple(JOINTS)


def test_wrong_password_is_an_authentication_error(fake: FakeController) -> None:
    with pytest.raises(rws.RwsAuthError, match="rejected the credentials") as info:
        _connect(fake, password="not-the-password")
    assert "not-the-password" not in str(info.value)


def test_unreachable_controller() -> None:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        port = sock.getsockname()[1]
    with pytest.raises(rws.RwsConnectionError, match="cannot reach RWS at http://127.0.0.1"):
        rws.connect(f"http://127.0.0.1:{port}", rw=6, timeout_s=2.0)


def test_password_never_in_logs_or_errors(
    fake: FakeController, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.DEBUG)
    texts: list[str] = []
    with _connect(fake) as robot:
        texts.append(repr(robot))
        robot.joints_deg()
        robot.write_rapid("T_ROB1", "StationMove", "sm_status", "0")
        fake.expire_sessions()
        robot.cartesian_mm()
        fake.inject_status(503, count=5)
        with pytest.raises(rws.RwsUnavailable) as busy:
            robot.controller_state()
        texts.append(str(busy.value))
        with pytest.raises(rws.RwsHttpError) as missing:
            robot.read_rapid("T_ROB1", "StationMove", "absent")
        texts.append(str(missing.value))
    wrong = PASSWORD + "-wrong"
    with pytest.raises(rws.RwsAuthError) as denied:
        _connect(fake, password=wrong)
    texts.append(str(denied.value))
    secrets = [PASSWORD, wrong]
    secrets += [base64.b64encode(f"station:{p}".encode()).decode() for p in (PASSWORD, wrong)]
    assert "HTTP Request" in caplog.text  # httpx itself logged at DEBUG/INFO
    for secret in secrets:
        assert secret not in caplog.text
        for text in texts:
            assert secret not in text


# --- TLS (RW7) -------------------------------------------------------------------------
@pytest.fixture
def rw7() -> Iterator[FakeController]:
    with FakeController("rw7", _state) as f:
        yield f


def test_tls_verification_off_accepts_the_self_signed_certificate(rw7: FakeController) -> None:
    with rws.connect(rw7.url, verify_tls=False) as robot:  # RW7 default user Admin/robotics
        assert robot.rw == 7 and robot.joints_deg() == tuple(JOINTS)


def test_tls_verification_with_the_controller_ca_file(rw7: FakeController) -> None:
    assert rw7.ca_file is not None and rw7.ca_file.is_file()
    with rws.connect(rw7.url, rw=7, verify_tls=str(rw7.ca_file)) as robot:
        assert robot.cartesian_mm() == tuple(FLANGE)


def test_tls_verification_without_the_ca_fails_clearly(rw7: FakeController) -> None:
    with pytest.raises(rws.RwsTlsError, match="TLS certificate of RWS at https://") as info:
        rws.connect(rw7.url, verify_tls=True)
    assert "--insecure" in str(info.value) and "\n" not in str(info.value)


def test_tls_verification_with_another_ca_fails(rw7: FakeController, tmp_path: Path) -> None:
    other = make_tls_files(tmp_path)
    with pytest.raises(rws.RwsTlsError, match="not trusted"):
        rws.connect(rw7.url, verify_tls=other.ca_cert)


def test_tls_ca_file_must_exist(rw7: FakeController, tmp_path: Path) -> None:
    with pytest.raises(rws.RwsUsageError, match="does not exist"):
        rws.connect(rw7.url, verify_tls=tmp_path / "missing.pem")


def test_rw7_fake_insists_on_rws2_headers_and_mastership(rw7: FakeController) -> None:
    """The fake holds clients to the RWS 2.0 rules a real OmniCore enforces."""
    auth = ("Admin", "robotics")
    with httpx.Client(base_url=rw7.url, verify=False, auth=auth) as http:
        assert http.get("/rw/panel/opmode").status_code == 406  # no hal+json;v=2.0
        hal = {"Accept": "application/hal+json;v=2.0"}
        form = {**hal, "Content-Type": "application/x-www-form-urlencoded;v=2.0"}
        path = "/rw/rapid/symbol/RAPID/T_ROB1/StationMove/sm_status/data"
        denied = http.post(path, headers=form, content=b"value=1")
        assert denied.status_code == 403 and "mastership" in denied.json()["status"]["msg"]
        assert http.post("/rw/mastership/edit/request", headers=form).status_code == 204
        assert http.post(path, headers=form, content=b"value=1").status_code == 204
        assert http.post("/rw/mastership/edit/release", headers=form).status_code == 204
    assert rw7.rapid_value("sm_status") == "1"


def test_wrong_dialect_is_named(rw7: FakeController) -> None:
    with pytest.raises(rws.RwsAuthError, match="speaks RWS 2.0"):
        rws.connect(rw7.url, rw=6, verify_tls=False)


MODULE = ("MODULE Compensated\n"
          "  CONST jointtarget jt_home := [[0,0,0,0,30,0],[9E9,9E9,9E9,9E9,9E9,9E9]];\n"
          "ENDMODULE\n")


def test_a_module_is_uploaded_and_loaded_with_mastership(fake: FakeController) -> None:
    """fileservice PUT, then loadmod (RW6 under explicit edit mastership, RW7 implicit);
    refused while RAPID runs and for a file the controller does not have."""
    with _connect(fake) as robot:
        robot.upload_file("$HOME/Compensated.mod", MODULE.encode())
        assert fake.files["$HOME/Compensated.mod"] == MODULE.encode()
        with pytest.raises(rws.RwsHttpError, match="task is executing"):
            robot.load_module("$HOME/Compensated.mod")
        fake.set_rapid_running(False)
        with pytest.raises(rws.RwsHttpError, match="no file"):
            robot.load_module("$HOME/Other.mod")
        robot.load_module("$HOME/Compensated.mod")
        assert robot.modules() == ["StationMove", "Compensated"]
        robot.load_module("$HOME/Compensated.mod")  # replaced, not loaded twice
        assert robot.modules() == ["StationMove", "Compensated"]
        with pytest.raises(rws.RwsUsageError, match="file path"):
            robot.upload_file("$HOME/../etc/passwd", b"x")
