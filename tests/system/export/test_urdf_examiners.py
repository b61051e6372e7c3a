"""`station urdf`: the nominal URDF of every robot file and a calibrated URDF, examined by
two independent URDF readers (yourdfpy and pinocchio) against the station's own FK; the
robot files' DH against the ROS-Industrial URDFs' joint origins; the IRB 120's nominal URDF
against the controller-reported flange positions of the RobotCali poses."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

import numpy as np
import pinocchio
import pytest
import yourdfpy

from station.compensate.frames import rotation_error, rz
from station.compensate.pose import forward_pose
from station.model.calibration import Calibration
from station.model.digest import with_digest
from station.model.kinematics import Geometry
from station.robots import load_robot
from station.sim.truth import make_truth
from tests.cli import ROOT, assert_clean_error, station
from tests.compensation import calibration_of

FAMILY = ["irb120", "irb1200", "irb1600", "irb2600", "irb4600", "irb6700"]
N_POSES = 1000
ROBOTCALI = ROOT / "fixtures" / "robotcali" / "robotcali_120.csv"

# The ROS-Industrial URDFs' joint origins (xyz, m; every rpy 0) and axes, joint_1..joint_6,
# read from ros-industrial/abb_experimental@20b9cf86 abb_<robot>_support/urdf/*_macro.xacro
# (irb120_3_58, irb1200_5_90, irb1600_8_145, irb2600_12_165, irb4600_60_205,
# irb6700_200_260); their tool0 is link_6 turned by rpy (0, 90 deg, 0).
ROS_I = {
    "irb120": [(0, 0, 0), (0, 0, 0.29), (0, 0, 0.27), (0, 0, 0.07), (0.302, 0, 0), (0.072, 0, 0)],
    "irb1200": [(0, 0, 0.3991), (0, 0, 0), (0, 0, 0.448), (0, 0, 0.042), (0.451, 0, 0),
                (0.082, 0, 0)],
    "irb1600": [(0, 0, 0), (0.15, 0, 0.4865), (0, 0, 0.7), (0.3, 0, 0), (0.3, 0, 0),
                (0.065, 0, 0)],
    "irb2600": [(0, 0, 0.445), (0.15, 0, 0), (0, 0, 0.7), (0, 0, 0.115), (0.795, 0, 0),
                (0.085, 0, 0)],
    "irb4600": [(0, 0, 0.495), (0.175, 0, 0), (0, 0, 0.9), (0, 0, 0.175), (0.96, 0, 0),
                (0.135, 0, 0)],
    "irb6700": [(0, 0, 0.78), (0.32, 0, 0), (0, 0, 1.125), (0, 0, 0.2), (1.1425, 0, 0),
                (0.2, 0, 0)],
}
ROS_I_AXES = ["0 0 1", "0 1 0", "0 1 0", "1 0 0", "0 1 0", "1 0 0"]


def _ros_i_urdf(key: str) -> str:
    """The ROS-I chain as a URDF (no meshes): the reference the robot files are checked on."""
    links = "".join(f'<link name="{n}"/>' for n in
                    ["base_link", *(f"link_{i}" for i in range(1, 7)), "tool0"])
    joints = ""
    for i, (xyz, axis) in enumerate(zip(ROS_I[key], ROS_I_AXES, strict=True)):
        parent = "base_link" if i == 0 else f"link_{i}"
        joints += (f'<joint name="joint_{i + 1}" type="revolute"><origin xyz="'
                   f'{" ".join(map(str, xyz))}" rpy="0 0 0"/><parent link="{parent}"/>'
                   f'<child link="link_{i + 1}"/><axis xyz="{axis}"/>'
                   f'<limit lower="-7" upper="7" effort="0" velocity="1"/></joint>')
    joints += ('<joint name="link_6-tool0" type="fixed"><origin xyz="0 0 0" rpy="0 1.5707963267'
               '948966 0"/><parent link="link_6"/><child link="tool0"/></joint>')
    return f'<robot name="{key}">{links}{joints}</robot>'


def _station_tool0(robot, geometry: Geometry, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The station's tool0: position (N, 3) mm and rotation (N, 3, 3)."""
    pose = forward_pose(q_rad, geometry)
    return pose.position_mm, pose.rotation @ rz(robot.tool0_rz_rad)


def _yourdfpy_tool0(text: str, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    model = yourdfpy.URDF.load(io.StringIO(text), load_meshes=False, build_scene_graph=True,
                               build_collision_scene_graph=False, load_collision_meshes=False)
    positions, rotations = [], []
    for q in q_rad:
        model.update_cfg(q)
        transform = model.get_transform("tool0", "base_link")
        positions.append(1000.0 * transform[:3, 3])
        rotations.append(transform[:3, :3])
    return np.array(positions), np.array(rotations)


def _pinocchio_tool0(text: str, q_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    model = pinocchio.buildModelFromXML(text)
    data = model.createData()
    frame = model.getFrameId("tool0")
    names = [model.names[j] for j in range(1, model.njoints)]
    assert names == [f"joint_{i}" for i in range(1, 7)]
    positions, rotations = [], []
    for q in q_rad:
        pinocchio.framesForwardKinematics(model, data, q)
        placement = data.oMf[frame]
        positions.append(1000.0 * placement.translation)
        rotations.append(placement.rotation.copy())
    return np.array(positions), np.array(rotations)


def _deviation(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]
               ) -> tuple[float, float]:
    position = float(np.max(np.linalg.norm(a[0] - b[0], axis=1)))
    angle = float(np.degrees(np.max(rotation_error(a[1], b[1])[1])))
    return position, angle


def _random_joints(robot, seed: int, n: int = N_POSES) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.radians(rng.uniform(robot.joint_min_deg, robot.joint_max_deg, (n, 6)))


@pytest.mark.parametrize("key", FAMILY)
def test_the_nominal_urdf_is_the_robot_files_fk(tmp_path, key):
    out = tmp_path / f"{key}.urdf"
    result = station("urdf", "--robot", key, "--out", out)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines() == [f"wrote {out}: {load_robot(key).model}, nominal"]
    text = out.read_text(encoding="utf-8")
    robot = load_robot(key)
    q = _random_joints(robot, seed=FAMILY.index(key))
    expected = _station_tool0(robot, Geometry.nominal(robot), q)
    for reader in (_yourdfpy_tool0, _pinocchio_tool0):
        position, angle = _deviation(reader(text, q), expected)
        assert position <= 1e-6 and angle <= 1e-6, (reader.__name__, position, angle)


@pytest.mark.parametrize("key", FAMILY)
def test_the_robot_files_dh_is_the_ros_industrial_chain(key):
    robot = load_robot(key)
    q = _random_joints(robot, seed=10 + FAMILY.index(key))
    expected = _station_tool0(robot, Geometry.nominal(robot), q)
    position, angle = _deviation(_yourdfpy_tool0(_ros_i_urdf(key), q), expected)
    assert position <= 1e-6 and angle <= 1e-6, (position, angle)


def _truth_calibration(key: str, seed: int) -> Calibration:
    """A virtual cell's hidden truth as a calibration (every DH deviation nonzero)."""
    return calibration_of(make_truth(seed, [1500.0, -900.0, 0.0], [25.0, 0.0, 45.0], -50.0,
                                     robot=key))


def _write_calibration(path: Path, calibration: Calibration) -> tuple[Path, str]:
    doc = with_digest(calibration.to_json())
    path.write_text(json.dumps(doc, indent=2) + "\n", encoding="utf-8")
    return path, doc["digest"]


@pytest.mark.parametrize("key", ["irb120", "irb4600"])
def test_the_calibrated_urdf_is_the_calibrated_fk(tmp_path, key):
    calibration = _truth_calibration(key, seed=4)
    cal, digest = _write_calibration(tmp_path / "CAL.json", calibration)
    out = tmp_path / "calibrated.urdf"
    result = station("urdf", cal, "--robot", key, "--out", out)
    assert result.returncode == 0, result.stderr
    line, = result.stdout.strip().splitlines()
    assert digest in line and "not carried: the cable anchor, hook and cable zero" in line
    text = out.read_text(encoding="utf-8")
    assert f"calibration {digest}" in text and "NOT carried" in text
    robot = load_robot(key)
    geometry = calibration.layout.geometry(calibration.values)
    flange = Geometry(geometry.a_mm, geometry.d_mm, geometry.alpha_rad,
                      geometry.theta_offset_rad, geometry.beta_rad, np.zeros(3))
    q = _random_joints(robot, seed=20)
    expected = _station_tool0(robot, flange, q)
    for reader in (_yourdfpy_tool0, _pinocchio_tool0):
        position, angle = _deviation(reader(text, q), expected)
        assert position <= 1e-6 and angle <= 1e-6, (reader.__name__, position, angle)
    # and it is not the nominal: the calibration moved tool0 by a fraction of a mm or more
    nominal = _station_tool0(robot, Geometry.nominal(robot), q)
    assert _deviation(_pinocchio_tool0(text, q), nominal)[0] > 0.1


def test_the_irb120_urdf_matches_the_controller_on_robotcali(tmp_path):
    out = tmp_path / "irb120.urdf"
    assert station("urdf", "--robot", "irb120", "--out", out).returncode == 0
    with ROBOTCALI.open(encoding="utf-8") as handle:
        rows = [[float(v) for v in row] for row in csv.reader(handle) if row[0] != "x"]
    data = np.array(rows)
    controller, q = data[:, :3], np.radians(data[:, 3:9])
    text = out.read_text(encoding="utf-8")
    robot = load_robot("irb120")
    fk = forward_pose(q, Geometry.nominal(robot)).position_mm
    for reader in (_yourdfpy_tool0, _pinocchio_tool0):
        error = np.linalg.norm(reader(text, q)[0] - controller, axis=1)
        # the joints are rounded to 0.1 deg: the robot file's FK is as far off (README)
        np.testing.assert_allclose(error, np.linalg.norm(fk - controller, axis=1), atol=1e-6)
        assert 0.25 < np.median(error) < 0.40 and error.max() < 0.7


def test_a_calibration_of_another_robot_is_refused(tmp_path):
    cal, _ = _write_calibration(tmp_path / "CAL.json", _truth_calibration("irb120", seed=0))
    out = tmp_path / "x.urdf"
    assert_clean_error(station("urdf", cal, "--robot", "irb2600", "--out", out),
                       "a calibration of robot 'irb120'", "not of 'irb2600'")
    assert not out.exists()


def test_an_impossible_robot_file_is_one_line_and_exit_2(tmp_path):
    text = (ROOT / "station" / "robots" / "irb120.toml").read_text(encoding="utf-8")
    path = tmp_path / "robot.toml"
    path.write_text(text.replace("reach_mm = 580.0", "reach_mm = 850.0", 1), encoding="utf-8")
    out = tmp_path / "r.urdf"
    assert_clean_error(station("urdf", "--robot", path, "--out", out), "disagrees")
    assert not out.exists()


def test_an_existing_urdf_is_refused_without_force(tmp_path):
    out = tmp_path / "r.urdf"
    out.write_text("keep", encoding="utf-8")
    assert_clean_error(station("urdf", "--robot", "irb120", "--out", out), "already exists")
    assert out.read_text(encoding="utf-8") == "keep"
    assert station("urdf", "--robot", "irb120", "--out", out, "--force").returncode == 0
    assert_clean_error(station("urdf", "--out", out, "--force"), "--robot")
