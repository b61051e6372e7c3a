"""Reference-pose visits in a plan: inserted every N poses, found again, idempotent."""

from __future__ import annotations

import numpy as np
import pytest

from station.errors import StationError
from station.plan.reference import reference_rows, with_reference_visits


def _plan(n):
    return np.column_stack([np.arange(n, dtype=float), np.zeros((n, 4)), np.full(n, 30.0)])


def test_the_first_pose_is_visited_after_every_n_poses_and_at_the_end():
    plan = with_reference_visits(_plan(120), 10)
    assert plan.shape == (132, 6)
    visits = np.flatnonzero(reference_rows(plan))
    assert visits.size == 13 and visits[0] == 0 and visits[-1] == 131
    assert np.diff(visits).tolist() == [10] + [11] * 11  # ten plan poses between visits
    assert np.all(plan[visits] == plan[0])
    others = plan[~reference_rows(plan)]
    np.testing.assert_array_equal(others, _plan(120)[1:])  # every pose once, in order


def test_a_short_last_stretch_still_ends_with_a_visit():
    plan = with_reference_visits(_plan(12), 5)
    assert np.flatnonzero(reference_rows(plan)).tolist() == [0, 5, 11, 14]


def test_inserting_twice_gives_the_same_plan_and_a_plain_plan_has_no_visits():
    once = with_reference_visits(_plan(30), 7)
    np.testing.assert_array_equal(with_reference_visits(once, 7), once)
    assert not reference_rows(_plan(30)).any()
    assert reference_rows(np.empty((0, 6))).size == 0
    with pytest.raises(StationError):
        with_reference_visits(_plan(5), 0)


def test_with_the_cell_every_move_to_and_from_a_visit_keeps_the_cable_clear():
    from station.plan.design import PlanSettings, check_plan_clearance, make_plan

    settings = PlanSettings(n=60, seed=3)
    plan = make_plan(settings, compare_random=False).joints_deg
    with_visits = with_reference_visits(plan, 6, settings)
    check_plan_clearance(with_visits, settings, "plan with visits")  # raises if not clear
    visits = np.flatnonzero(reference_rows(with_visits))
    assert visits.size >= 8  # nearly every visit found a clear place (ideally 11)
    others = with_visits[~reference_rows(with_visits)]
    np.testing.assert_array_equal(others, plan[1:])  # the tour itself is untouched
