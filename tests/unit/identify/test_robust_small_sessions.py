"""Few poses per parameter: a block of gross errors is still found and reported as one
block (the window start of `station.identify.robust_fit`), and a clean session is not
given one."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.benchmarks.robust import SIM_CONFIG, identify
from station.config.cell import load_config


@pytest.fixture(scope="module")
def small_session():
    """The virtual cell's 40-pose plan (seed 1) read with the noise of a 20-sample mean."""
    from station.plan.design import make_plan
    from station.run.sim_cell import sim_settings
    from station.sim import VirtualCell

    config = load_config(SIM_CONFIG)
    cell = VirtualCell(sim_settings(config, seed=1))
    plan = make_plan(config.plan_settings(n=40, seed=1), compare_random=False).joints_deg
    exact = cell.fresh_poses(plan)
    rng = np.random.default_rng(100)
    return dataclasses.replace(exact, length_mm=exact.length_mm
                               + rng.normal(0.0, 0.0045, exact.n_poses))


@pytest.mark.parametrize("offset_mm", [1.0, -0.5])
def test_a_block_in_a_small_session_is_found_and_reported_as_one_block(small_session,
                                                                       offset_mm):
    lengths = small_session.length_mm.copy()
    lengths[13:19] += offset_mm  # a slipped hook for 6 of 40 poses
    cal = identify(dataclasses.replace(small_session, length_mm=lengths), "cartesian",
                   cv_folds=0)
    assert cal.outliers == list(range(13, 19))
    assert cal.report.outlier_blocks == [(13, 18)]


def test_a_clean_small_session_gets_no_block(small_session):
    cal = identify(small_session, "cartesian", cv_folds=0)
    assert cal.report.outlier_blocks == []
    assert len(cal.outliers) <= 1
