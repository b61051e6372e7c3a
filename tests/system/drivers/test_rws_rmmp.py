"""RMMP acceptance: the compensation module loaded in manual mode, on the RW6 and RW7 fakes,
follows ABB's flow (RWS 1.0 manual 3HAC050973, "Operations on RMMP"): the station asks
for RMMP, tells the operator to accept it on the FlexPendant, polls until the pendant
grants it, loads, and gives the privilege back; a denial or silence is one line naming
what the controller wants. Without RMMP the fakes refuse as a controller does.
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from drivers.abb import rapid, rws
from drivers.abb.rws.fake import FakeController, Pendant
from station.errors import StationError
from station.run.compensate import load_program_module

pytestmark = pytest.mark.system

MODULE = "MODULE Compensated\n  CONST num k := 1;\nENDMODULE\n"


def _state() -> tuple[list[float], list[float]]:
    return [0.0, 0.0, 0.0, 0.0, 30.0, 0.0], [374.0, 0.0, 630.0]


@pytest.fixture(params=["rw6", "rw7"])
def fake(request: pytest.FixtureRequest) -> Iterator[FakeController]:
    with FakeController(request.param, _state, pendant=Pendant("grant", 0.1)) as f:
        f.set_operation_mode("MANR")
        f.set_rapid_running(False)
        yield f


@pytest.fixture()
def robot(fake: FakeController) -> Iterator[rws.RwsClient]:
    verify = fake.ca_file if fake.ca_file is not None else True
    with rws.connect(fake.url, verify_tls=verify) as client:
        yield client


@pytest.fixture()
def module(tmp_path: Path) -> Path:
    path = tmp_path / "Compensated.mod"
    path.write_text(MODULE)
    return path


def test_without_rmmp_manual_mode_refuses_the_load(fake: FakeController,
                                                    robot: rws.RwsClient) -> None:
    robot.upload_file("$HOME/Compensated.mod", MODULE.encode())
    with pytest.raises(rws.RwsHttpError, match="RMMP") as info:
        robot.load_module("$HOME/Compensated.mod")
    assert info.value.status == 403 and "\n" not in str(info.value)
    with pytest.raises(rws.RwsHttpError, match="RMMP"):
        robot.write_rapid(rapid.TASK, rapid.MODULE, rapid.REQ_SEQ, "1")
    assert fake.modules(rapid.TASK) == [rapid.MODULE]


def test_granted_the_module_is_loaded(fake: FakeController, robot: rws.RwsClient,
                                      module: Path) -> None:
    told: list[str] = []
    where = load_program_module(robot, module, notify=told.append)
    assert where == "T_ROB1 ($HOME/Compensated.mod)"
    assert fake.modules(rapid.TASK) == [rapid.MODULE, "Compensated"]
    assert len(told) == 1 and "FlexPendant" in told[0] and "RMMP" in told[0]
    assert fake.stats.rmmp_requests == 1
    assert fake.access.master is None  # mastership released ...
    with pytest.raises(rws.RwsHttpError, match="RMMP"):  # ... and RMMP given back
        robot.load_module("$HOME/Compensated.mod")


def test_denied_nothing_is_sent(fake: FakeController, robot: rws.RwsClient,
                                module: Path) -> None:
    fake.pendant = Pendant("deny", 0.05)
    with pytest.raises(StationError) as info:
        load_program_module(robot, module)
    text = str(info.value)
    assert "denied" in text and "accept the request on the FlexPendant" in text
    assert "\n" not in text
    assert fake.files == {} and fake.modules(rapid.TASK) == [rapid.MODULE]


def test_unanswered_the_request_is_cancelled(fake: FakeController,
                                             robot: rws.RwsClient) -> None:
    fake.pendant = Pendant("ignore")
    with pytest.raises(rws.RwsAccessRefused, match="nobody accepted .* within 0.3 s"):
        robot.request_rmmp(timeout_s=0.3, poll_s=0.05)
    assert fake.stats.rmmp_requests == 1
    fake.pendant = Pendant("grant", 0.0)  # a request still pending would be granted now
    with pytest.raises(rws.RwsHttpError, match="RMMP"):
        robot.write_rapid(rapid.TASK, rapid.MODULE, rapid.REQ_SEQ, "0")


def test_leaving_manual_mode_ends_rmmp(fake: FakeController, robot: rws.RwsClient) -> None:
    robot.request_rmmp(poll_s=0.02)
    robot.write_rapid(rapid.TASK, rapid.MODULE, rapid.REQ_SEQ, "0")
    fake.set_operation_mode("AUTO")
    fake.set_operation_mode("MANR")
    with pytest.raises(rws.RwsHttpError, match="RMMP"):
        robot.write_rapid(rapid.TASK, rapid.MODULE, rapid.REQ_SEQ, "0")


def test_an_idle_session_expires_and_the_client_logs_in_again() -> None:
    with FakeController("rw6", _state, idle_timeout_s=0.2) as fake, \
            rws.connect(fake.url) as robot:
        time.sleep(0.3)
        assert robot.operation_mode() == "AUTO"
        assert fake.stats.sessions_created == 2  # the idle session was forgotten: 401
        assert fake.stats.sessions_expired == 1
