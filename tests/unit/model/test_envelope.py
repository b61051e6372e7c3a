"""The validity envelope: range, nearest scaled distance, JSON round trip."""

from __future__ import annotations

import json

import numpy as np
import pytest

from station.errors import StationError
from station.model.envelope import MARGIN_FRACTION, MIN_SCALE_DEG, Envelope


def _grid_poses() -> np.ndarray:
    """A 5 x 5 grid in joints 1 and 2 (0..40 deg), the wrist held fixed."""
    a, b = np.meshgrid(np.linspace(0, 40, 5), np.linspace(0, 40, 5))
    joints = np.zeros((25, 6))
    joints[:, 0], joints[:, 1] = a.ravel(), b.ravel()
    joints[:, 4] = 30.0
    return joints


def test_scale_is_the_span_with_a_floor_and_the_radius_the_widest_gap():
    env = Envelope.from_joints(_grid_poses())
    np.testing.assert_allclose(env.scale_deg, [40, 40, MIN_SCALE_DEG, MIN_SCALE_DEG,
                                               MIN_SCALE_DEG, MIN_SCALE_DEG])
    assert env.radius == pytest.approx(10.0 / 40.0)  # grid step over the span
    np.testing.assert_allclose(env.distance(_grid_poses()), 0.0)
    assert env.contains(_grid_poses()).all()


def test_a_pose_just_inside_and_just_outside_a_fixed_joint():
    env = Envelope.from_joints(_grid_poses())
    margin_deg = MARGIN_FRACTION * MIN_SCALE_DEG  # joint 5 was held at 30 deg
    inside, outside = _grid_poses()[:2].copy(), _grid_poses()[:2].copy()
    inside[:, 4] += 0.9 * margin_deg
    outside[:, 4] += 1.1 * margin_deg
    assert env.contains(inside).all()
    assert not env.contains(outside).any()
    assert not env.within_range(outside).any()


def test_a_pose_in_the_range_but_far_from_every_training_pose_is_outside():
    joints = _grid_poses()
    keep = ~((joints[:, 0] > 15) & (joints[:, 1] > 15))  # a hole in one corner
    env = Envelope.from_joints(joints[keep])
    hole = np.array([[35.0, 35.0, 0, 0, 30.0, 0]])
    assert env.within_range(hole).all()
    assert env.distance(hole)[0] > env.radius
    assert not env.contains(hole).any()
    just_off = joints[keep][:1].copy()
    just_off[0, 0] += 0.9 * env.radius * env.scale_deg[0]
    assert env.contains(just_off).all()


def test_json_round_trip_and_malformed_records():
    env = Envelope.from_joints(_grid_poses())
    again = Envelope.from_json(json.loads(json.dumps(env.to_json())))
    probe = np.array([[12.0, 7.0, 0.5, 0, 30.2, 0], [90.0, 0, 0, 0, 30, 0]])
    np.testing.assert_allclose(again.distance(probe), env.distance(probe))
    np.testing.assert_array_equal(again.contains(probe), env.contains(probe))
    with pytest.raises(StationError, match="malformed"):
        Envelope.from_json({"joints_deg": [[0, 0]]})
    bad = env.to_json() | {"scale_deg": [0.0] * 6}
    with pytest.raises(StationError, match="malformed"):
        Envelope.from_json(bad)
    with pytest.raises(StationError, match="joints"):
        env.distance(np.zeros((1, 5)))


def test_a_calibration_records_its_envelope_in_cal_json(tmp_path, robotcali_csv):
    from station.identify.calibrate import Settings, calibrate
    from station.model.calibration import read_calibration
    from station.model.digest import with_digest
    from station.session.pose_files import load_poses

    data = load_poses(robotcali_csv)
    cal = calibrate(data, Settings(method="lm", cv_folds=0))
    path = tmp_path / "cal.json"
    cal.write(path)
    doc = json.loads(path.read_text())
    assert doc["envelope"]["n_poses"] == data.n_poses - len(cal.outliers)
    again = read_calibration(path)
    assert again.envelope is not None and again.envelope.contains(data.joints_deg).all()
    doc["envelope"]["radius"] = "wide"
    path.write_text(json.dumps(doc))
    with pytest.raises(StationError, match="cal.json: the calibration's content does not match"):
        read_calibration(path)  # an edited file is refused by its digest first (issue 24)
    path.write_text(json.dumps(with_digest(doc)))  # edited and digested anew: the check itself
    with pytest.raises(StationError, match="cal.json: envelope record is malformed"):
        read_calibration(path)
