"""The plan step: the cell's D-optimal plan, with reference visits when asked."""

from __future__ import annotations

from typing import Any

import numpy as np

from station.config.cell import CellConfig


def cell_plan(cell: CellConfig, n_poses: int, seed: int, *, compare_random: bool = True,
              reference_every: int | None = None, progress: Any = None
              ) -> tuple[Any, np.ndarray]:
    """The plan step: the D-optimal plan for the cell (`station.plan.design.Plan`) and its joint
    targets, deg, with the reference visits when asked (seconds of CPU). progress(stage,
    text): told as each stage starts (`station.plan.design.PLAN_STAGES`)."""
    from station.plan.design import make_plan

    settings = cell.plan_settings(n=n_poses, seed=seed)
    plan = make_plan(settings, compare_random=compare_random, progress=progress)
    joints = plan.joints_deg
    if reference_every is not None:
        from station.plan.reference import with_reference_visits

        joints = with_reference_visits(joints, reference_every, settings)
    return plan, joints
