"""The predicted aligned 3D error of a plan: posterior algebra, alignment, monotonicity."""

from __future__ import annotations

import numpy as np
import pytest

from station.identify.prior import GeometrySigma
from station.plan.design import PlanSettings, candidate_pool
from station.plan.uncertainty import (
    _remove_rigid_motions,
    length_sigma_mm,
    predicted_position_sigma_mm,
    workspace_poses,
)

SETTINGS = PlanSettings()
GEOMETRY = GeometrySigma(anchor_mm=5.0, hook_mm=1.0, cable_zero_mm=2.0)


@pytest.fixture(scope="module")
def poses():
    return candidate_pool(SETTINGS, 90, np.random.default_rng(7))


@pytest.fixture(scope="module")
def workspace():
    return workspace_poses(SETTINGS, 120)


def test_rigid_motions_of_the_whole_point_set_are_no_error():
    rng = np.random.default_rng(1)
    p = rng.normal(size=(40, 3)) * 300
    omega, shift = rng.normal(size=3) * 1e-3, rng.normal(size=3)
    rigid = (np.cross(omega, p - p.mean(axis=0)) + shift).reshape(-1, 1)
    bend = (p**2 * 1e-4).reshape(-1, 1)  # not a rigid motion
    out = _remove_rigid_motions(np.hstack([rigid, bend]), p)
    assert np.max(np.abs(out[:, 0])) < 1e-9
    assert np.linalg.norm(out[:, 1]) > 0.1 * np.linalg.norm(bend)


def test_more_poses_and_less_noise_predict_less_error(poses, workspace):
    def predict(q, sigma):
        return predicted_position_sigma_mm(q, SETTINGS, length_sigma=sigma,
                                           geometry_sigma=GEOMETRY, workspace_deg=workspace)

    few, many = predict(poses[:30], 0.005), predict(poses, 0.005)
    assert many < few  # information only adds up
    assert predict(poses, 0.02) > many
    # no data worth the name: the prior alone, an upper bound; very good data: far below
    prior_only = predict(poses, 1e3)
    assert few < prior_only and predict(poses, 1e-4) < 0.1 * prior_only


def test_length_sigma_of_the_cartesian_model():
    assert length_sigma_mm(0.02, 20, 0.01) == pytest.approx(np.sqrt(0.02**2 / 20 + 0.01**2 / 12))


def test_the_readout_adds_in_quadrature(poses, workspace):
    from station.plan.uncertainty import readout_sigma_mm

    bare = predicted_position_sigma_mm(poses, SETTINGS, length_sigma=0.005,
                                       geometry_sigma=GEOMETRY, workspace_deg=workspace)
    read = readout_sigma_mm(0.01)
    assert read == pytest.approx(0.005)
    total = predicted_position_sigma_mm(poses, SETTINGS, length_sigma=0.005,
                                        geometry_sigma=GEOMETRY, workspace_deg=workspace,
                                        readout_sigma=read)
    assert total == pytest.approx(np.hypot(bare, read))
