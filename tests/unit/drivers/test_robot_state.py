"""drivers.abb.robot_state: what the fakes accept from a state function."""

from __future__ import annotations

import math

import pytest

from drivers.abb.robot_state import IDENTITY_QUAT, RobotState, as_state

JOINTS = (100.0, 20.0, -30.0, 170.0, -40.0, -100.0)


def test_plain_pair_gets_identity_orientation() -> None:
    state = as_state((JOINTS, (1.0, 2.0, 3.0)))
    assert state.orient_quat == IDENTITY_QUAT and state.cfx == 0


def test_quaternion_is_normalised_and_confdata_has_quadrants() -> None:
    state = as_state((JOINTS, (1.0, 2.0, 3.0), (2.0, 0.0, 0.0, 0.0), 5))
    assert state.orient_quat == (1.0, 0.0, 0.0, 0.0)
    assert state.confdata() == (1, 1, -2, 5)


@pytest.mark.parametrize(
    "value",
    [
        (JOINTS,),
        (JOINTS[:5], (0.0, 0.0, 0.0)),
        (JOINTS, (0.0, 0.0, math.nan)),
        (JOINTS, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0)),
        (JOINTS, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0)),
        (JOINTS, (0.0, 0.0, 0.0), IDENTITY_QUAT, 8),
    ],
)
def test_bad_states_are_refused(value: tuple) -> None:
    with pytest.raises(ValueError):
        as_state(value)


def test_robot_state_passes_through() -> None:
    state = RobotState(JOINTS, (1.0, 2.0, 3.0))
    assert as_state(state) == state
