"""The validation plan: fresh poses inside the envelope, its layout, and the figures."""

from __future__ import annotations

import numpy as np
import pytest

from station.config.cell import load_config
from station.errors import StationError
from station.model.envelope import Envelope
from station.plan.design import candidate_pool, feasible
from station.validate.evaluation import (
    ValidationPlan,
    choose_poses,
    evaluate,
    repeatability,
    truth_errors,
)
from tests.compensation import truth, truth_calibration

CELL = load_config(None)


def _training(seed: int = 5) -> np.ndarray:
    return candidate_pool(CELL.plan_settings(n=120, seed=seed), 120, np.random.default_rng(seed))


def test_fresh_poses_are_inside_the_envelope_and_not_training_poses():
    training = _training()
    envelope = Envelope.from_joints(training)
    calibration = truth_calibration(0, envelope)
    settings = CELL.plan_settings(n=12, seed=0)
    plan = choose_poses(calibration, settings, 12, seed=0, digest="d" * 64)
    assert plan.n_poses == 12 and plan.repeat == (0, 1, 2) and plan.visits == 5
    assert envelope.contains(plan.intended_deg).all()
    assert envelope.contains(plan.compensated_deg).all()
    assert np.all(envelope.distance(plan.intended_deg) > 0)
    assert feasible(plan.compensated_deg, settings)[0].all()
    # the compensated joints put the true hook on the intended point
    np.testing.assert_allclose(truth(0).hook_position_mm(plan.compensated_deg),
                               plan.intended_mm(), atol=1e-5)
    # seeded: the same seed gives the same poses, another seed others
    again = choose_poses(calibration, settings, 12, seed=0, digest="d" * 64)
    np.testing.assert_array_equal(again.intended_deg, plan.intended_deg)
    other = choose_poses(calibration, settings, 12, seed=1, digest="d" * 64)
    assert not np.allclose(other.intended_deg, plan.intended_deg)
    # round trip through the session's record
    back = ValidationPlan.from_json(plan.to_json(), "test")
    np.testing.assert_array_equal(back.joints_deg(), plan.joints_deg())


def test_too_many_poses_for_a_small_envelope_is_one_clear_error():
    pose = _training()[0]
    envelope = Envelope.from_joints(np.array([pose, pose + 0.5, pose - 0.5]))
    with pytest.raises(StationError, match="too many for this calibration"):
        choose_poses(truth_calibration(0, envelope), CELL.plan_settings(n=30), 30, 0, "d")


def test_layout_and_figures():
    calibration = truth_calibration(0)
    plan = choose_poses(calibration, CELL.plan_settings(n=4, seed=0), 4, seed=0, digest="d")
    joints = plan.joints_deg()
    assert joints.shape == (2 * (4 + 15), 6)
    first, visits = plan.rows("compensated")
    np.testing.assert_array_equal(joints[first], plan.compensated_deg)
    np.testing.assert_array_equal(joints[visits[1]], np.tile(plan.compensated_deg[1], (5, 1)))
    first, visits = plan.rows("uncompensated")
    np.testing.assert_array_equal(joints[first], plan.intended_deg)
    # measured = the true lengths at the joints visited, plus a known offset per pass
    t = truth(0)
    measured = t.length_mm(joints)
    measured[: plan.pass_size] += 0.01
    measured[5] = np.nan  # a repeat visit that was skipped
    doc = evaluate(plan, measured)
    assert doc["compensated"]["rmse_mm"] == pytest.approx(0.01, abs=1e-4)  # joints to 1e-6 deg
    assert doc["compensated"]["repeatability"][1]["visits"] == 4
    assert doc["compensated"]["repeatability_mm"] == pytest.approx(0.0, abs=1e-9)
    assert doc["uncompensated"]["rmse_mm"] > 0.3
    assert doc["uncompensated"]["n_measured"] == 4
    assert len(doc["poses"]) == 4


def test_repeatability_is_iso_9283_style():
    rp = repeatability(np.array([1.0, 1.1, 0.9, 1.0, 1.0]))
    deviation = np.array([0.0, 0.1, 0.1, 0.0, 0.0])
    assert rp["rp_mm"] == pytest.approx(deviation.mean() + 3 * deviation.std(ddof=1))
    assert rp["spread_mm"] == pytest.approx(0.2)


def test_truth_errors_remove_only_the_axis1_gauge():
    calibration = truth_calibration(0)
    plan = choose_poses(calibration, CELL.plan_settings(n=10, seed=0), 10, seed=0, digest="d")
    doc = truth_errors(truth(0), plan)
    assert doc["compensated"]["max_mm"] < 1e-5
    assert doc["uncompensated"]["rmse_mm"] > 0.3
    removed = doc["removed"]
    # compensating with the truth itself leaves nothing to remove (but the rounding of the
    # plan's joints to 1e-6 deg)
    assert abs(removed["rotation_about_axis1_deg"]) < 1e-6
    assert abs(removed["shift_along_axis1_mm"]) < 1e-6
