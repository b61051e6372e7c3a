"""Each robot's virtual cell: its robot, a drawstring that covers the workspace, the
errors of sim-real.toml scaled to it, and a plan that finds poses."""

from __future__ import annotations

import numpy as np
import pytest

from station.config.cell import load_config
from station.plan.design import feasible, joint_ranges
from station.robots import load_robot
from tests.conftest import ROOT

CELLS = ROOT / "fixtures" / "cells"
NEW = ["irb1200", "irb1600", "irb2600", "irb4600", "irb6700"]


@pytest.mark.parametrize("key", NEW)
def test_the_cell_is_the_robots_and_scaled_to_it(key):
    config = load_config(CELLS / f"sim-{key}.toml")
    robot = load_robot(key)
    assert config.robot == key
    low, high = config.geometry.cable_range_mm
    assert 1000.0 < high <= 5000.0  # 1.5-5 m drawstrings: longer than sim.toml's 1 m
    anchor = np.asarray(config.geometry.anchor_mm)
    # the anchor is beyond the arm's reach of the base (the cable's room) but within the
    # sensor's range of the farthest point of the workspace box it must reach
    assert robot.published_reach_mm * 0.6 < np.hypot(*anchor[:2]) < high
    assert config.errors.active and config.errors.repeatability_mm == robot.repeatability_mm


@pytest.mark.parametrize("key", NEW)
def test_the_plan_finds_poses_in_the_cell(key):
    config = load_config(CELLS / f"sim-{key}.toml")
    settings = config.plan_settings()
    robot = load_robot(key)
    low, high = joint_ranges(robot, settings.workspace)
    q = np.random.default_rng(0).uniform(low, high, (4000, 6))
    ok, _ = feasible(q, settings, robot)
    assert ok.mean() > 0.1  # sim-real.toml on the IRB 120: about a quarter
