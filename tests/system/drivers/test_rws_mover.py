"""RapidMover and the StationMove handshake against the fake controller's RAPID loop."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator, Sequence

import pytest

from drivers.abb import rapid, rws
from drivers.abb.rws.fake import FakeController

pytestmark = pytest.mark.system


class Cell:
    """A minimal virtual cell: the robot is where the last finished move put it."""

    def __init__(self, move_s: float = 0.05) -> None:
        self.joints = [0.0, 0.0, 0.0, 0.0, 30.0, 0.0]
        self.move_s = move_s
        self.release = threading.Event()
        self.release.set()
        self.started = threading.Event()
        self.fail: str | None = None
        self.moves: list[tuple[float, ...]] = []

    def state(self) -> tuple[list[float], list[float]]:
        return list(self.joints), [300.0 + self.joints[0], 0.0, 500.0]

    def move(self, target: Sequence[float]) -> None:
        self.started.set()
        time.sleep(self.move_s)
        self.release.wait(timeout=10.0)
        if self.fail:
            raise RuntimeError(self.fail)
        self.joints = list(target)
        self.moves.append(tuple(target))


@pytest.fixture(params=["rw6", "rw7"])
def setup(request: pytest.FixtureRequest) -> Iterator[tuple[Cell, FakeController, rws.RwsClient]]:
    cell = Cell()
    with FakeController(request.param, cell.state, cell.move) as fake:
        verify = fake.ca_file if fake.dialect == "rw7" else True
        with rws.connect(fake.url, verify_tls=verify) as client:  # type: ignore[arg-type]
            yield cell, fake, client
        cell.release.set()


def test_move_to_reaches_the_target(setup: tuple[Cell, FakeController, rws.RwsClient]) -> None:
    cell, fake, client = setup
    mover = rws.RapidMover(client, poll_s=0.01)
    target = [12.5, -10.0, 20.0, 5.0, 45.0, -90.0]
    mover.move_to(target, timeout_s=10.0)
    assert cell.moves == [tuple(target)]
    assert client.joints_deg() == tuple(target)
    assert fake.rapid_value(rapid.REQ_SEQ) == fake.rapid_value(rapid.ACK_SEQ) == "1"
    assert fake.rapid_value(rapid.STATUS) == str(rapid.STATUS_IDLE)
    assert not mover.is_moving()
    mover.move_to([0, 0, 0, 0, 30, 0], timeout_s=10.0)
    assert fake.rapid_value(rapid.ACK_SEQ) == "2" and len(cell.moves) == 2


def test_is_moving_during_a_move(setup: tuple[Cell, FakeController, rws.RwsClient]) -> None:
    cell, fake, client = setup
    cell.release.clear()
    mover = rws.RapidMover(client, poll_s=0.01)
    errors: list[BaseException] = []

    def run() -> None:
        try:
            mover.move_to([1, 2, 3, 4, 5, 6], timeout_s=10.0)
        except BaseException as exc:  # reported below
            errors.append(exc)

    thread = threading.Thread(target=run)
    thread.start()
    assert cell.started.wait(5.0)
    assert mover.is_moving()
    assert fake.rapid_value(rapid.STATUS) == str(rapid.STATUS_MOVING)
    with pytest.raises(rws.RapidBusy, match="still serving request 1"):
        rws.RapidMover(client).move_to([0, 0, 0, 0, 0, 0], timeout_s=1.0)
    cell.release.set()
    thread.join(10.0)
    assert not errors and not mover.is_moving()
    assert cell.moves == [(1.0, 2.0, 3.0, 4.0, 5.0, 6.0)]


def test_target_outside_the_limits_is_refused_by_rapid(
    setup: tuple[Cell, FakeController, rws.RwsClient],
) -> None:
    cell, fake, client = setup
    with pytest.raises(rws.RapidMoveError, match="axis 3 target 85 deg outside limits"):
        rws.RapidMover(client, poll_s=0.01).move_to([0, 0, 85, 0, 0, 0], timeout_s=10.0)
    assert cell.moves == []
    assert fake.rapid_value(rapid.STATUS) == str(rapid.STATUS_ERROR)


def test_motion_errors_are_reported(setup: tuple[Cell, FakeController, rws.RwsClient]) -> None:
    cell, fake, client = setup
    mover = rws.RapidMover(client, poll_s=0.01)
    cell.fail = "collision detected"
    with pytest.raises(rws.RapidMoveError, match="MoveAbsJ failed: collision detected"):
        mover.move_to([1, 1, 1, 1, 1, 1], timeout_s=10.0)
    cell.fail = None
    fake.fail_next_move("ERRNO 41617")
    with pytest.raises(rws.RapidMoveError, match="ERRNO 41617"):
        mover.move_to([1, 1, 1, 1, 1, 1], timeout_s=10.0)
    mover.move_to([1, 1, 1, 1, 1, 1], timeout_s=10.0)  # the next one goes through
    assert fake.rapid_value(rapid.ERROR) == '""'


def test_timeout_when_the_robot_does_not_arrive(
    setup: tuple[Cell, FakeController, rws.RwsClient],
) -> None:
    cell, fake, client = setup
    cell.release.clear()
    with pytest.raises(rws.RapidMoveTimeout, match="did not report arrival for move request 1"):
        rws.RapidMover(client, poll_s=0.01).move_to([2, 2, 2, 2, 2, 2], timeout_s=0.3)
    cell.release.set()
    assert fake.wait_idle(10.0)


def test_rapid_not_running(setup: tuple[Cell, FakeController, rws.RwsClient]) -> None:
    cell, fake, client = setup
    client.stop_rapid()
    with pytest.raises(rws.RapidNotRunning, match="load StationMove into T_ROB1"):
        rws.RapidMover(client).move_to([0, 0, 0, 0, 0, 0], timeout_s=1.0)
    assert cell.moves == [] and fake.rapid_value(rapid.REQ_SEQ) == "0"


def test_rapid_stopping_mid_move_is_reported(
    setup: tuple[Cell, FakeController, rws.RwsClient],
) -> None:
    cell, fake, client = setup
    cell.release.clear()
    mover = rws.RapidMover(client, poll_s=0.01, running_check_s=0.05)
    timer = threading.Timer(0.2, fake.set_rapid_running, args=(False,))
    timer.start()
    with pytest.raises(rws.RapidNotRunning, match="RAPID stopped .* during move request 1"):
        mover.move_to([3, 3, 3, 3, 3, 3], timeout_s=10.0)
    timer.join()
    cell.release.set()


def test_sequence_numbers_wrap(setup: tuple[Cell, FakeController, rws.RwsClient]) -> None:
    _, fake, client = setup
    fake.set_rapid_value(rapid.REQ_SEQ, str(rapid.SEQ_MAX))
    fake.set_rapid_value(rapid.ACK_SEQ, str(rapid.SEQ_MAX))
    rws.RapidMover(client, poll_s=0.01).move_to([4, 4, 4, 4, 4, 4], timeout_s=10.0)
    assert fake.rapid_value(rapid.ACK_SEQ) == "1"


def test_bad_targets_are_rejected_before_the_wire(
    setup: tuple[Cell, FakeController, rws.RwsClient],
) -> None:
    _, fake, client = setup
    requests = fake.stats.requests
    with pytest.raises(rws.RwsUsageError, match="6 finite joint angles"):
        rws.RapidMover(client).move_to([0, 0, 0], timeout_s=1.0)
    with pytest.raises(rws.RwsUsageError):
        rws.RapidMover(client).move_to([0, 0, 0, 0, 0, float("nan")], timeout_s=1.0)
    assert fake.stats.requests == requests
