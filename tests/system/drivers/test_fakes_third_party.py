"""The fakes answer a third-party client as a real controller does (abb-robot-client 0.4).

abb-robot-client (Wason Technology / RPI, used against real IRC5 controllers) is a
RobotWare 6 client: RWS 1.0 over HTTP Digest and an EGM UDP receiver. It reads every
resource the station reads, with the field names RobotWare uses, so a fake that
answers it field for field is a fake the station can trust. The RobotWare 7 fields are
checked directly (that client speaks RWS 1.0 only).

The robot state comes from the virtual cell's nominal model, so the robtarget's and EGM's
quaternion must equal tool0's orientation from the forward kinematics.
"""

from __future__ import annotations

import json
import ssl
import subprocess
import sys
import time
from collections.abc import Iterator

import httpx
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from drivers.abb import rapid
from drivers.abb.egm import EgmStreamer
from drivers.abb.rws.fake import FakeController
from station.sim.cell import VirtualCell

rws_client = pytest.importorskip("abb_robot_client.rws")

# abb-robot-client's egm_pb2 and ours register the same protobuf package (abb.egm) in the
# default descriptor pool, so its EGM receiver runs in a process of its own.
EGM_RECEIVER = """
import json, sys
from abb_robot_client.egm import EGM
egm = EGM(port=0)
print(egm.socket.getsockname()[1], flush=True)
got = []
while len(got) < 10:
    ok, robot = egm.receive_from_robot(timeout=5.0)
    if not ok:
        break
    got.append(robot)
robot = got[-1]
print(json.dumps({"n": len(got), "joints": list(robot.joint_angles),
                  "pos": list(robot.cartesian[0]), "quat": list(robot.cartesian[1]),
                  "motors_on": robot.motors_on, "rapid_running": robot.rapid_running}))
"""

pytestmark = pytest.mark.system

JOINTS_DEG = np.array([100.0, 20.0, -30.0, 170.0, -40.0, -100.0])


@pytest.fixture(scope="module")
def cell() -> VirtualCell:
    return VirtualCell()  # its fakes are not started: only its readout is used


@pytest.fixture()
def rw6(cell: VirtualCell) -> Iterator[FakeController]:
    state = cell.readout(JOINTS_DEG)

    def move(target: object) -> None:
        time.sleep(0.05)

    with FakeController("rw6", lambda: state, move) as fake:
        yield fake


def _tool0_rotation(joints_deg: np.ndarray) -> np.ndarray:
    """tool0's rotation from the nominal forward kinematics: R_6 Rz(180 deg)."""
    from station.model.kinematics import Geometry, JointChain
    from station.robots import load_robot

    frames = JointChain(np.radians(joints_deg)[None]).frames(
        Geometry.nominal(load_robot("irb120"))
    )
    return frames.flange_columns[:, :, 0].T @ np.diag([-1.0, -1.0, 1.0])


def _rotation_of(quat_wxyz: np.ndarray) -> np.ndarray:
    w, x, y, z = quat_wxyz
    return Rotation.from_quat([x, y, z, w]).as_matrix()


def test_jointtarget(rw6: FakeController) -> None:
    target = rws_client.RWS(rw6.url).get_jointtarget()
    np.testing.assert_allclose(target.robax, JOINTS_DEG)  # the client keeps RWS's degrees
    np.testing.assert_allclose(target.extax, [9e9] * 6)


def test_robtarget_fields_and_orientation(rw6: FakeController, cell: VirtualCell) -> None:
    target = rws_client.RWS(rw6.url).get_robtarget()
    expected = cell.readout(JOINTS_DEG)
    np.testing.assert_allclose(target.trans, expected.flange_mm)
    assert abs(np.linalg.norm(target.rot) - 1.0) < 1e-12
    np.testing.assert_allclose(_rotation_of(target.rot), _tool0_rotation(JOINTS_DEG), atol=1e-9)
    # cf1, cf4, cf6: quadrants of axes 1, 4, 6; cfx 1: wrist in front, axis 5 negative.
    np.testing.assert_array_equal(target.robconf, [1, 1, -2, 1])
    np.testing.assert_array_equal(target.extax, [9e9] * 6)


def test_home_robtarget_is_the_irb120_home(cell: VirtualCell) -> None:
    state = cell.readout(np.zeros(6))
    np.testing.assert_allclose(state.flange_mm, [374.0, 0.0, 630.0], atol=1e-9)
    np.testing.assert_allclose(state.orient_quat, [0.5**0.5, 0.0, 0.5**0.5, 0.0], atol=1e-12)
    assert state.cfx == 0


def test_stationmove_handshake_through_rapid_variables(rw6: FakeController) -> None:
    client = rws_client.RWS(rw6.url)
    var = f"{rapid.MODULE}/{{}}"
    target = rws_client.JointTarget(np.radians([10.0, 5.0, -5.0, 0.0, 30.0, 0.0]),
                                    np.radians([9e9] * 6))
    client.set_rapid_variable_jointtarget(var.format(rapid.TARGET), target)
    client.set_rapid_variable_num(var.format(rapid.REQ_SEQ), 1)
    deadline = time.monotonic() + 5.0
    while client.get_rapid_variable_num(var.format(rapid.ACK_SEQ)) != 1:
        assert time.monotonic() < deadline, "the fake never acknowledged the move"
        time.sleep(0.02)
    assert client.get_rapid_variable_num(var.format(rapid.STATUS)) == rapid.STATUS_IDLE
    assert client.get_rapid_variable(var.format(rapid.ERROR)) == '""'
    read_back = client.get_rapid_variable_jointtarget(var.format(rapid.TARGET))
    np.testing.assert_allclose(np.degrees(read_back.robax), [10.0, 5.0, -5.0, 0.0, 30.0, 0.0])


def test_rw7_robtarget_fields(cell: VirtualCell) -> None:
    state = cell.readout(JOINTS_DEG)
    with FakeController("rw7", lambda: state, user="u", password="p") as fake:
        reply = httpx.get(
            fake.url + "/rw/motionsystem/mechunits/ROB_1/robtarget",
            params={"coordinate": "Base", "tool": "tool0", "wobj": "wobj0"},
            headers={"Accept": "application/hal+json;v=2.0"},
            auth=("u", "p"), verify=ssl.create_default_context(cafile=str(fake.ca_file)),
        )
    reply.raise_for_status()
    fields = reply.json()["state"][0]
    assert fields["_type"] == "ms-robtargets" and fields["_title"] == "ROB_1"
    expected = {"x", "y", "z", "q1", "q2", "q3", "q4", "cf1", "cf4", "cf6", "cfx"}
    expected |= {f"eax{c}" for c in "abcdef"}
    assert expected <= set(fields)
    quat = np.array([float(fields[f"q{i}"]) for i in range(1, 5)])
    np.testing.assert_allclose(quat, state.orient_quat)


def test_egm_receiver_gets_joints_position_and_unit_orientation(cell: VirtualCell) -> None:
    state = cell.readout(JOINTS_DEG)
    receiver = subprocess.Popen([sys.executable, "-c", EGM_RECEIVER], stdout=subprocess.PIPE,
                                text=True)
    try:
        assert receiver.stdout is not None
        port = int(receiver.stdout.readline())
        with EgmStreamer(port, lambda: state, rate_hz=250.0):
            out, _ = receiver.communicate(timeout=20)
    finally:
        if receiver.poll() is None:
            receiver.kill()
            receiver.wait()
    robot = json.loads(out)
    assert robot["n"] == 10
    np.testing.assert_allclose(robot["joints"], JOINTS_DEG)
    np.testing.assert_allclose(robot["pos"], state.flange_mm)
    quat = np.array(robot["quat"])
    assert abs(np.linalg.norm(quat) - 1.0) < 1e-12
    np.testing.assert_allclose(_rotation_of(quat), _tool0_rotation(JOINTS_DEG), atol=1e-9)
    assert robot["motors_on"] and robot["rapid_running"]
