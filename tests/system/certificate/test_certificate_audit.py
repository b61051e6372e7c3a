"""The certificate's audit trail: skipped poses a resumed run collected later are not "given
up", the verdict's exit code (0 PASS, 1 FAIL/INCOMPLETE), and `station info` lists skips."""

from __future__ import annotations

import datetime as dt
import json

import numpy as np
import pytest

from station.certificate.model import SessionFile, build_certificate
from station.identify.calibrate import Settings, calibrate
from station.model.data import read_csv
from station.session import PoseRecord, SessionWriter, read_session, schema
from station.session.audit import given_up, skipped_poses
from tests.cli import station
from tests.system.certificate.test_certificate_cli import IDENTITY, T0_S

pytestmark = pytest.mark.system

FAST = Settings(method="slm", model="cartesian", cv_folds=2, seed=0)
ISSUED = dt.datetime(2026, 12, 15, 9, 0, tzinfo=dt.UTC)
SKIPPED = (0, 2)


def record(data, i: int, t: float) -> PoseRecord:
    length = float(data.length_mm[i])
    return PoseRecord(
        plan_index=i, t_start_s=t, t_end_s=t + 2.0, joints_deg=data.joints_deg[i],
        joints_spread_deg=np.zeros(6), cartesian_mm=data.cartesian_mm[i],
        cartesian_spread_mm=np.zeros(3), length_mm=length, length_spread_mm=0.01, n_samples=3,
        flags=0, raw_time_s=t + np.array([0.0, 1.0, 2.0]),
        raw_length_mm=length + np.array([-0.01, 0.0, 0.01]),
    )


@pytest.fixture(scope="module", params=[2, 1], ids=["v2", "v1"])
def resumed_session(request, tmp_path_factory, robotcali_csv):
    """Poses 0 and 2 skipped in the first run (logged), collected after a resume; the
    first run wrote today's format (the pose a field of the event) or version 1 (named
    in the message only)."""
    path = tmp_path_factory.mktemp("audit") / "resumed.h5"
    data = read_csv(robotcali_csv)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(schema, "VERSION", request.param)
        with SessionWriter.create(path, IDENTITY, {}, data.joints_deg) as writer:
            for i in range(data.n_poses):
                t = T0_S + 10.0 * i
                if i in SKIPPED:
                    writer.log_event("skipped", f"plan pose {i}: rejected 3 times; last: robot "
                                     "not at the target (q2 off by 0.300 deg, limit 0.05)",
                                     time_s=t, plan_index=i)
                else:
                    writer.append_pose(record(data, i, t))
            writer.close(complete=False)
    with SessionWriter.resume(path) as writer:
        for i in SKIPPED:
            writer.append_pose(record(data, i, T0_S + 2000.0 + i))
        writer.close(complete=True)
    return path


def test_skipped_then_collected_is_not_listed_as_given_up(resumed_session):
    session = read_session(resumed_session)
    assert [s.plan_index for s in skipped_poses(session)] == list(SKIPPED)
    assert given_up(session) == []
    cert = build_certificate(session, SessionFile.of(resumed_session),
                             calibrate(session.pose_data(), FAST), FAST, 0.3, ISSUED)
    prov = cert["provenance"]
    assert prov["skipped"] == []  # today's code listed both as "given up, not in the data"
    assert [e["reason"][:12] for e in prov["skipped_then_collected"]] == [
        "plan pose 0:", "plan pose 2:"]
    assert prov["n_poses"] == 120 and prov["missing_plan_indices"] == []


def test_info_lists_skipped_poses(resumed_session):
    result = station("info", resumed_session)
    assert result.returncode == 0, result.stderr
    assert "skipped    0 given up, 2 skipped then collected after a resume" in result.stdout
    assert "plan pose 2 (collected later)" in result.stdout and "robot not at the target" in \
        result.stdout
    doc = json.loads(station("info", resumed_session, "--json").stdout)
    assert [(s["plan_index"], s["collected_later"]) for s in doc["skipped"]] == [
        (0, True), (2, True)]
