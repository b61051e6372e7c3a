"""Reference-pose visits in a plan: the first pose measured again every N poses.

Every visit sees the same true cable length, so their spread over the collection is the
drift of the cable zero (`station.identify.drift`). A visit is an ordinary plan row, an
exact copy of row 0, so it survives every plan file (CSV, a session's plan) without a new
column: `reference_rows` finds the visits as the rows equal to row 0. Insert the visits
after the plan is ordered for motion, so the ordering cannot move them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from station.errors import StationError
from station.plan.clearance import check_moves
from station.robots import load_robot

if TYPE_CHECKING:
    from station.plan.design import PlanSettings


def reference_rows(plan_joints_deg: np.ndarray) -> np.ndarray:
    """Boolean mask of the reference-pose visits (row 0 and its exact copies); all False
    when row 0 is never visited again."""
    plan = np.asarray(plan_joints_deg, float)
    if plan.shape[0] == 0:
        return np.zeros(0, bool)
    same = np.all(plan == plan[0], axis=1)
    return same if same.sum() > 1 else np.zeros(plan.shape[0], bool)


def with_reference_visits(plan_joints_deg: np.ndarray, every: int,
                          settings: PlanSettings | None = None) -> np.ndarray:
    """The plan with row 0 inserted again after every `every` poses and at the end.

    Visits already in the plan (copies of row 0) are removed first, so applying this
    twice gives the same plan. 120 poses, every 10: 132 rows, 13 visits of pose 0.
    With `settings`, every move to and from a visit keeps the cable clear of the links
    (`station.plan.clearance`): a visit whose moves would not is placed up to every // 2
    poses earlier or later, nearest first, or left out when no place nearby is clear.
    """
    if every < 1:
        raise StationError(f"--reference-every {every}: must be at least 1 pose")
    plan = np.asarray(plan_joints_deg, float)
    if plan.shape[0] == 0:
        return plan.copy()
    keep = ~reference_rows(plan)
    keep[0] = True
    poses = plan[keep]
    n = poses.shape[0]
    wanted = list(range(every, n, every)) + [n]  # insert before these pose indices
    if settings is not None:
        wanted = _clear_places(poses, wanted, every, settings)
    rows: list[np.ndarray] = []
    start = 0
    for place in wanted:
        rows.append(poses[start:place])
        rows.append(poses[:1])
        start = place
    rows.append(poses[start:])
    return np.concatenate(rows)


def _clear_places(poses: np.ndarray, wanted: list[int], every: int,
                  settings: PlanSettings) -> list[int]:
    """For each wanted place (insert before pose index p), the nearest place whose two
    moves (pose p-1 -> pose 0 -> pose p) keep the cable clear; places left out if none."""
    robot = load_robot(settings.robot)
    n = poses.shape[0]
    reach = max(every // 2, 1)
    places, taken = [], {0}
    for want in wanted:
        candidates = sorted({p for p in range(want - reach, want + reach + 1) if 1 <= p <= n}
                            - taken, key=lambda p: (abs(p - want), p))
        if not candidates:
            continue
        before = poses[[p - 1 for p in candidates]]
        after = poses[[min(p, n - 1) for p in candidates]]
        home = np.repeat(poses[:1], len(candidates), axis=0)
        ws = settings.workspace
        ok_in = check_moves(robot, before, home, settings.anchor_mm, settings.hook_mm,
                            ws.cable_clearance_mm).ok
        ok_out = check_moves(robot, home, after, settings.anchor_mm, settings.hook_mm,
                             ws.cable_clearance_mm).ok
        ok_out = ok_out | (np.array(candidates) == n)  # the last visit: no move after it
        clear = np.flatnonzero(ok_in & ok_out)
        if clear.size:
            places.append(candidates[int(clear[0])])
            taken.add(places[-1])
    return sorted(places)
