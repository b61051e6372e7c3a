"""The certificate's robustness section: blocks of outliers with their residuals, the
outlier share and warnings, and the cable-zero drift; valid against the schema."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.certificate import robustness
from station.certificate.document import schema_errors
from station.certificate.model import SessionFile, build_certificate
from station.identify.calibrate import Settings, calibrate
from tests.unit.certificate.test_certificate_model import ISSUED, SHA, memory_session

SETTINGS = Settings(method="slm", model="cartesian", cv_folds=2, seed=0)
BLOCK = slice(60, 75)


@pytest.fixture(scope="module")
def blocked(robotcali_csv):
    """The RobotCali session (one 4 mm outlier at row 30) with rows 60-74 3 mm too long."""
    session = memory_session(robotcali_csv)
    poses = session.poses
    length = poses.length_mm.copy()
    length[BLOCK] += 3.0
    session = dataclasses.replace(session, poses=dataclasses.replace(poses, length_mm=length))
    calibration = calibrate(session.pose_data(), SETTINGS)
    return session, calibration


def test_the_block_is_listed_with_its_rows_plan_poses_times_and_residuals(blocked):
    session, cal = blocked
    section = robustness.section(session, cal)
    assert [(b["first_row"], b["last_row"]) for b in section["blocks"]] == [(60, 74)]
    block = section["blocks"][0]
    assert block["n_poses"] == 15 and block["first_plan_index"] == 60
    assert block["start_utc"] < block["end_utc"]
    assert block["mean_residual_mm"] == pytest.approx(-3.0, abs=0.3)  # predicted - measured
    assert section["outlier_share"] == pytest.approx(16 / 120, abs=1e-4)
    assert any("block" in w for w in section["warnings"])
    assert section["drift"]["status"] == "no_reference"
    assert "could not be estimated" in section["drift"]["message"]
    titles = dict(robustness.listings({"robustness": section}))
    assert titles["Blocks of consecutive outliers (the set-up probably changed there)"][0] \
        .startswith("session rows 60-74 (15 poses, plan poses 60-74")


def test_the_certificate_carries_the_section_and_validates(blocked):
    session, cal = blocked
    cert = build_certificate(session, SessionFile("memory.h5", SHA, 1234), cal, SETTINGS,
                             0.3, ISSUED)
    assert cert["robustness"]["blocks"][0]["first_row"] == 60
    cert = {**cert, "pdf_sha256": "0" * 64, "digest_sha256": "0" * 64}
    assert schema_errors(cert) == []
    assert cert["method"]["outlier_rule"].startswith("|r| / s >= 4.685")
    assert np.isfinite(cert["robustness"]["blocks"][0]["max_abs_residual_mm"])
