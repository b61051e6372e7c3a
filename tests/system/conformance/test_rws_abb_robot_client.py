"""abb-robot-client 0.4 (Wason Technology / RPI, written against real IRC5 controllers)
against the fake RobotWare 6 controller: the state resources, jointtarget and robtarget,
RAPID variables, a file uploaded and read back through the file service, the task list
with start and stop, and the mastership rule that refuses a second client.

The client asks for JSON with `json=1` on its resource calls but not on the file service,
whose GET returns the file's bytes and whose PUT takes them (RWS 1.0 manual 3HAC050973,
"File service"); its start() reads /rw/rapid/tasks first ("Get RAPID tasks").
"""

from __future__ import annotations

import numpy as np
import pytest

from drivers.abb import rapid
from drivers.abb.rws.fake import FakeController
from tests.system.conformance.conftest import FLANGE, JOINTS

rws_client = pytest.importorskip("abb_robot_client.rws")

pytestmark = pytest.mark.system

MODULE = b"MODULE Compensated\n  CONST num k := 1;\nENDMODULE\n"


def test_state_resources(rw6: FakeController) -> None:
    client = rws_client.RWS(rw6.url)
    assert client.get_controller_state() == "motoron"
    assert client.get_operation_mode() == "AUTO"
    execution = client.get_execution_state()
    assert (execution.ctrlexecstate, execution.cycle) == ("running", "forever")


def test_jointtarget_and_robtarget(rw6: FakeController) -> None:
    client = rws_client.RWS(rw6.url)
    np.testing.assert_allclose(client.get_jointtarget().robax, JOINTS)
    target = client.get_robtarget()
    np.testing.assert_allclose(target.trans, FLANGE)
    np.testing.assert_allclose(target.extax, [9e9] * 6)


def test_rapid_variables(rw6: FakeController) -> None:
    client = rws_client.RWS(rw6.url)
    name = f"{rapid.MODULE}/{rapid.REQ_SEQ}"
    client.set_rapid_variable_num(name, 0)
    assert client.get_rapid_variable_num(name) == 0
    target = rws_client.JointTarget(np.radians([1.0, 2.0, 3.0, 4.0, 5.0, 6.0]),
                                    np.radians([9e9] * 6))
    client.set_rapid_variable_jointtarget(f"{rapid.MODULE}/{rapid.TARGET}", target)
    back = client.get_rapid_variable_jointtarget(f"{rapid.MODULE}/{rapid.TARGET}")
    np.testing.assert_allclose(np.degrees(back.robax), [1.0, 2.0, 3.0, 4.0, 5.0, 6.0])
    with pytest.raises(rws_client.ABBException):  # a string is not a num
        client.set_rapid_variable(f"{rapid.MODULE}/{rapid.REQ_SEQ}", '"x"')


def test_a_file_is_uploaded_listed_and_read_back(rw6: FakeController) -> None:
    client = rws_client.RWS(rw6.url)
    client.upload_file("$HOME/Compensated.mod", MODULE)
    assert rw6.files["$HOME/Compensated.mod"] == MODULE
    assert client.read_file("$HOME/Compensated.mod") == MODULE
    assert client.list_files("$HOME") == ["Compensated.mod"]
    client.delete_file("$HOME/Compensated.mod")
    with pytest.raises(Exception, match="File not found"):
        client.read_file("$HOME/Compensated.mod")


def test_start_reads_the_tasks_then_stop_and_start(rw6: FakeController) -> None:
    client = rws_client.RWS(rw6.url)
    tasks = client.get_tasks()
    assert tasks[rapid.TASK].motiontask and tasks[rapid.TASK].active
    client.stop()
    assert client.get_execution_state().ctrlexecstate == "stopped"
    client.start(cycle="forever")
    assert client.get_execution_state().ctrlexecstate == "running"


def test_a_second_client_cannot_write_while_one_holds_mastership(rw6: FakeController) -> None:
    """3HAC050973 "Mastership request": FORBIDDEN(403); PC SDK "Mastership": "other remote
    clients will not be allowed write access" while one holds it."""
    holder, other = rws_client.RWS(rw6.url), rws_client.RWS(rw6.url)
    holder._do_post("rw/mastership?action=request")
    with pytest.raises(rws_client.ABBException):
        other.set_rapid_variable_num(f"{rapid.MODULE}/{rapid.REQ_SEQ}", 7)
    with pytest.raises(rws_client.ABBException):
        other.stop()
    assert rw6.rapid_running and rw6.rapid_value(rapid.REQ_SEQ) == "0"
    holder._do_post("rw/mastership?action=release")
    other.stop()  # mastership free again: taken for the call
    assert not rw6.rapid_running
