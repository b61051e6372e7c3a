"""The URDF builder's parts: roll-pitch-yaw, the frames, and what a URDF cannot carry."""

from __future__ import annotations

import dataclasses
import types
import xml.etree.ElementTree as ET

import numpy as np
import pytest

from station.export.urdf import FRAMES, _rx, _ry, _rz, build_urdf, not_carried, rpy
from station.robots import load_robot
from tests.compensation import truth_calibration


def _matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    return (_rz(yaw) @ _ry(pitch) @ _rx(roll))[:3, :3]


def test_rpy_gives_back_the_rotation_including_pitch_90():
    rng = np.random.default_rng(0)
    angles = [tuple(a) for a in rng.uniform(-np.pi, np.pi, (200, 3))]
    angles += [(0.3, np.pi / 2, 0.0), (0.0, -np.pi / 2, 1.0), (0.0, np.pi / 2, 0.0)]
    for roll, pitch, yaw in angles:
        m = _matrix(roll, pitch, yaw)
        np.testing.assert_allclose(_matrix(*rpy(m)), m, atol=1e-12)


def test_the_urdf_has_the_ros_industrial_frames_and_joints():
    robot = load_robot("irb2600")
    root = ET.fromstring(build_urdf(robot).text)
    assert [link.get("name") for link in root.iter("link")] == list(FRAMES)
    joints = {j.get("name"): j for j in root.iter("joint")}
    assert list(joints) == ["base_link-base", *(f"joint_{i}" for i in range(1, 7)),
                            "joint_6-flange", "link_6-tool0"]
    limit = joints["joint_2"].find("limit")
    assert float(limit.get("lower")) == pytest.approx(np.radians(robot.joint_min_deg[1]))
    assert float(limit.get("velocity")) == pytest.approx(np.radians(robot.max_speed_deg_s[1]))
    assert joints["link_6-tool0"].find("origin").get("rpy").split()[1].startswith("1.5707963")


def test_what_a_urdf_cannot_carry_is_named():
    calibration = truth_calibration(seed=0)
    assert not_carried(None) == ()
    assert not_carried(calibration) == ("the cable anchor, hook and cable zero (the cell's, "
                                        "not the robot's)",)
    with_terms = dataclasses.replace(
        calibration, terms=types.SimpleNamespace(families=("compliance", "backlash")),
        correction=object(), digest="d" * 64)
    left = not_carried(with_terms)
    assert left[0].startswith("term families compliance, backlash")
    assert "the non-parametric correction" in left
    text = build_urdf(load_robot("irb120"), with_terms).text
    comment = next(line for line in text.splitlines() if "NOT carried" in line)
    assert "compliance, backlash" in comment and "non-parametric" in comment
    assert f"calibration {'d' * 64} (truth, joints model, 120 poses)" in text
    # a calibration in memory (never read from CAL.json): its digest computed, as CAL.json's
    digest = calibration.to_json()["digest"]
    assert len(digest) == 64 and build_urdf(load_robot("irb120"), calibration).digest == digest


def test_a_calibrated_urdf_moves_the_joint_origins_by_the_identified_deviations():
    calibration = truth_calibration(seed=0)
    robot = load_robot("irb120")
    nominal = ET.fromstring(build_urdf(robot).text)
    calibrated = ET.fromstring(build_urdf(robot, calibration).text)

    def origin(root, name):
        joint = next(j for j in root.iter("joint") if j.get("name") == name)
        return np.array(joint.find("origin").get("xyz").split(), float)

    # joint_3's origin is link 2's a2 (m): it moves by the identified da2
    moved = 1000.0 * (origin(calibrated, "joint_3") - origin(nominal, "joint_3"))
    da2 = calibration.values[4]
    assert np.linalg.norm(moved) == pytest.approx(abs(da2), rel=0.05)
