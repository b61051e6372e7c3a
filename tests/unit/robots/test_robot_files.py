"""Every robot file loads with every figure, and a missing or impossible figure is refused
with one line naming the file and the figure (StationError: the CLI's exit 2)."""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np
import pytest

from station.errors import StationError
from station.robots import ROBOTS_DIR, Robot, load_robot, robot_keys
from station.robots.robot import load_robot as load_robot_direct

FAMILY = ["irb120", "irb1200", "irb1600", "irb2600", "irb4600", "irb6700"]
IRB120 = (ROBOTS_DIR / "irb120.toml").read_text(encoding="utf-8")
IRB6700 = (ROBOTS_DIR / "irb6700.toml").read_text(encoding="utf-8")


def test_the_package_face_is_the_module():
    assert load_robot is load_robot_direct and Robot.__module__ == "station.robots.robot"
    assert set(FAMILY) <= set(robot_keys())


@pytest.mark.parametrize("key", FAMILY)
def test_every_robot_file_has_every_figure(key):
    robot = load_robot(key)
    assert robot.key == key and robot.model.startswith("ABB IRB")
    assert robot.tolerances is not None and robot.masses is not None
    assert robot.max_speed_deg_s is not None and robot.max_accel_deg_s2 is not None
    assert robot.stiffness_nm_per_rad is not None and robot.repeatability_mm is not None
    assert robot.plausible_correction is not None and robot.capsules
    assert robot.published_reach_mm is not None and robot.payload_kg is not None
    # the reach in the product's name is the DH's wrist reach (the loader checks 1 %)
    assert abs(robot.wrist_reach_mm - robot.published_reach_mm) < 6.0
    source = (ROBOTS_DIR / f"{key}.toml").read_text(encoding="utf-8")
    for table in ("tolerances.source", "prior_scale", "plausible_correction", "masses",
                  "stiffness"):
        body = source.split(f"[{table}]", 1)[1]
        assert re.search(r"^source\s*=|^length_mm\s*=", body, re.M), (key, table)


@pytest.mark.parametrize("key", FAMILY[1:])
def test_the_plausible_flange_correction_scales_with_the_reach(key):
    robot = load_robot(key)
    plausible = robot.plausible_correction
    assert plausible.scaled_from == (5.0, 580.0)
    assert plausible.flange_mm == pytest.approx(5.0 * robot.published_reach_mm / 580.0)
    assert load_robot("irb120").plausible_correction.flange_mm == 5.0  # given, not scaled


def _write(tmp_path: Path, text: str) -> Path:
    path = tmp_path / "robot.toml"
    path.write_text(text, encoding="utf-8")
    return path


BROKEN = [
    # (replace this, with that, the message names)
    ('a_mm = [0.0, 270.0, 70.0, 0.0, 0.0, 0.0]\n', "", "a_mm"),  # a missing figure
    ("[repeatability]\npose_mm = 0.01", "[repeatability]\nzero_mm = 0.01", "pose_mm"),
    ("max_deg = [165.0,", "max_deg = [-170.0,", "min_deg must be below max_deg"),
    ("min_deg = [-165.0,", "min_deg = [-2.88,", None),  # radians: still in order, accepted
    ("max_deg = [165.0, 110.0, 70.0, 160.0, 120.0, 400.0]",
     "max_deg = [165.0, 110.0, 70.0, 160.0, 120.0, 4000.0]", "720"),
    ("a_mm = [0.0, 270.0,", "a_mm = [0.0, -270.0,", "upper arm"),
    ("reach_mm = 580.0", "reach_mm = 850.0", "reach_mm 850 disagrees"),
    ("payload_kg = 3.0", "payload_kg = -3.0", "payload_kg must be > 0"),
    ("length_mm = 0.5 ", "length_mm = 0.0 ", "[tolerances]"),
    ("typical_nm_per_rad = [1.0e5,", "typical_nm_per_rad = [-1.0e5,", "[stiffness]"),
    ("max_speed_deg_s = [250.0,", "max_speed_deg_s = [0.0,", "[motion]"),
    ("factor_1sigma = 3.0", "factor_1sigma = 1.0", "[prior_scale]"),
    ("flange_mm = 5.0", "flange_mm = 5.0\nat_reach_mm = 0.0", "at_reach_mm must be > 0"),
    ("hayati_links = [2]", "hayati_links = [9]", "hayati_links"),
    ("d_mm = [290.0, 0.0, 0.0, 302.0, 0.0, 72.0]", "d_mm = [290.0, 0.0, 0.0, 302.0, 0.0]",
     "6 joints"),
    ("d_mm = [290.0,", "d_mm = [nan,", "finite"),
    ("max_deg = [165.0, 110.0, 70.0, 160.0, 120.0, 400.0]",
     "max_deg = [165.0, 110.0, 70.0, 160.0, 120.0]", "6 joints"),
    ("a_mm = [0.0, 270.0, 70.0, 0.0, 0.0, 0.0]", "a_mm = 270.0", "6 joints"),
    ("alpha_deg = [", "alpha_deg = [\"x\", ", "not a valid robot definition"),
    ("radius_mm = 95.0", "radius_mm = -95.0", "[[capsules]]"),
]


@pytest.mark.parametrize(("old", "new", "names"), BROKEN)
def test_a_missing_or_impossible_figure_is_one_line(tmp_path, old, new, names):
    assert old in IRB120, old
    path = _write(tmp_path, IRB120.replace(old, new, 1))
    if names is None:
        load_robot(path)
        return
    with pytest.raises(StationError) as info:
        load_robot(path)
    message = str(info.value)
    assert "\n" not in message and str(path) in message and names in message


def test_at_reach_needs_the_robots_reach(tmp_path):
    text = IRB6700.replace('reach_mm = 2600.0', '', 1)
    with pytest.raises(StationError, match="at_reach_mm needs"):
        load_robot(_write(tmp_path, text))


def test_masses_and_capsules_are_in_their_links():
    for key in FAMILY:
        robot = load_robot(key)
        assert np.all(robot.masses.mass_kg > 0)
        assert {c.link for c in robot.capsules} == {0, 1, 2, 3, 4, 5}
