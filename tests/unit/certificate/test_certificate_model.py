"""Certificate content: figure rounding, id, digest, the dict built from a session and a
calibration (in memory, no files), the schema, and the comparison `station verify` uses."""

from __future__ import annotations

import copy
import dataclasses
import datetime as dt
import json
import math
import re

import numpy as np
import pytest

from station.certificate.document import schema_errors, validate_certificate
from station.certificate.figures import FORMATS, format_figure, round_figure
from station.certificate.model import (
    FALLBACK_PRIOR_MM,
    SessionFile,
    build_certificate,
    certificate_id,
    content_digest,
    legacy_certificate_id,
    settings_from_json,
    settings_json,
)
from station.certificate.pdf import register_map_text
from station.certificate.verify import compare, count_figures
from station.errors import StationError
from station.identify.calibrate import Settings, calibrate
from station.model.data import read_csv
from station.session import Event, PoseFlag, PoseTable, RawSamples, Session

ISSUED = dt.datetime(2026, 5, 9, 7, 35, 25, tzinfo=dt.UTC)
# The unregularised fit (--prior none): its kinematic parameters run far beyond tolerance.
FAST = Settings(method="slm", model="cartesian", cv_folds=2, seed=0, prior="none", terms=())
SHA = "ab" * 32
OUTLIER_ROW = 30
T0_S = 1_778_312_125.0  # 2026-05-09T07:35:25Z


def memory_session(csv_path, outlier_mm: float = 4.0) -> Session:
    """The RobotCali poses as an in-memory Session: timestamps 10 s apart, one pose made an
    outlier, a 121st plan pose that was rejected (logged, never stored)."""
    data = read_csv(csv_path)
    n = data.n_poses
    length = data.length_mm.copy()
    length[OUTLIER_ROW] += outlier_mm
    t_start = T0_S + 10.0 * np.arange(n)
    nan6, nan3 = np.full((n, 6), np.nan), np.full((n, 3), np.nan)
    poses = PoseTable(
        plan_index=np.arange(n, dtype="<i4"),
        t_start_s=t_start,
        t_end_s=t_start + 2.0,
        joints_deg=data.joints_deg,
        joints_spread_deg=nan6,
        cartesian_mm=data.cartesian_mm,
        cartesian_spread_mm=nan3,
        length_mm=length,
        length_spread_mm=np.full(n, 0.01),
        n_samples=np.full(n, 5, dtype="<i4"),
        flags=np.zeros(n, dtype="<u4"),
        raw_start=np.zeros(n, dtype="<i8"),
        raw_count=np.zeros(n, dtype="<i8"),
        crc32=np.zeros(n, dtype="<u4"),
    )
    poses.flags[5] = int(PoseFlag.RETRIED)
    empty = np.empty(0)
    plan = np.vstack([data.joints_deg, data.joints_deg[:1] + 1.0])
    return Session(
        path="memory.h5",
        version=1,
        created="2026-05-09T07:30:00.000Z",
        complete=True,
        station_version="0.1.0",
        identity={
            "robot": {"model": "IRB 120", "serial": "120-501234", "controller": "IRC5 Compact",
                      "robotware": "6.15.01"},
            "sensor": {"model": "SX50-1000", "serial": "S-77"},
            "indicator": {"model": "Lumel N31U", "serial": "N-9",
                          "register_map": {"device": {"name": "lumel-n31u"},
                                           "modbus": {"unit": 1, "register": 7000}}},
            "operator": "A. Tester",
        },
        attributes={"completed": "2026-05-09T08:00:00.000Z"},
        config={},
        plan_joints_deg=plan,
        poses=poses,
        raw=RawSamples(
            pose_row=empty.astype("<i4"), time_s=empty, length_mm=empty,
            joints_deg=np.empty((0, 6)), starts=poses.raw_start, counts=poses.raw_count,
        ),
        events=(
            Event(T0_S - 60, "create", "session created"),
            Event(T0_S + 118.0, "reject", "plan pose 12: joints moved 0.3 deg"),
            Event(T0_S + 1300.0, "skipped", "plan pose 120: rejected 3 times; last: cable "
                  "length unstable (spread 0.80 mm)"),
        ),
    )


@pytest.fixture(scope="module")
def session(robotcali_csv) -> Session:
    return memory_session(robotcali_csv)


@pytest.fixture(scope="module")
def calibration(session):
    return calibrate(session.pose_data(), FAST)


@pytest.fixture(scope="module")
def tame(calibration):
    """The calibration with every kinematic deviation at zero: all parameters plausible;
    and, as if its session's noise were known, a model that explains the data."""
    out = copy.deepcopy(calibration)
    out.values[:24] = 0.0
    out.report.adequacy = {"chi2_per_dof": 1.0, "sensor_sigma_mm": 0.3,
                             "residual_sigma_mm": 0.3, "adequate": True,
                             "message": "the model explains the data (set by the test)"}
    return out


@pytest.fixture(scope="module")
def cert(session, calibration):
    return build_certificate(session, SessionFile("memory.h5", SHA, 1234), calibration, FAST,
                             0.3, ISSUED)


# ----------------------------------------------------------------- figures


@pytest.mark.parametrize("kind", list(FORMATS))
def test_rounded_figure_prints_as_the_unrounded_one(kind):
    rng = np.random.default_rng(1)
    for value in np.concatenate([rng.normal(0, 1, 200), rng.normal(0, 1e5, 50), [0.00004]]):
        rounded = round_figure(float(value), kind)
        assert format_figure(rounded, kind) == format(float(value), FORMATS[kind]) or (
            format(float(value), FORMATS[kind]).startswith("-") and rounded == 0.0
        )
        # what the JSON holds prints identically after a JSON round trip
        assert format_figure(json.loads(json.dumps(rounded)), kind) == format_figure(rounded,
                                                                                     kind)


def test_no_negative_zero_and_none():
    assert format_figure(round_figure(-0.00001, "length_mm"), "length_mm") == "0.0000"
    assert round_figure(None, "length_mm") is None
    assert round_figure(math.nan, "length_mm") is None
    assert format_figure(None, "length_mm") == "-"
    assert format_figure(round_figure(122221.55, "ratio"), "ratio") == "1.22e+05"


# ----------------------------------------------------------------- id and digest


def test_legacy_certificate_id_is_the_rule_old_certificates_were_issued_with():
    a = legacy_certificate_id(SHA, FAST, "2026-05-09", 0.3)
    assert re.fullmatch(r"SC-20260509-[0-9A-F]{10}", a)
    assert legacy_certificate_id(SHA, FAST, "2026-05-09", 0.3) == a
    assert legacy_certificate_id("cd" * 32, FAST, "2026-05-09", 0.3) != a
    lm = Settings(method="lm", model="cartesian", cv_folds=2)
    assert legacy_certificate_id(SHA, lm, "2026-05-09", 0.3) != a
    assert legacy_certificate_id(SHA, FAST, "2026-05-10", 0.3) != a
    assert legacy_certificate_id(SHA, FAST, "2026-05-09", 0.25) != a


def test_certificate_id_derives_from_the_content(cert):
    """Issue 24: two certificates that say anything different never share an id (the
    INCOMPLETE one and the later PASS one of a session did); the same content issued
    again the same day has the same id, whatever the time of day or the software."""
    a = cert["certificate_id"]
    assert re.fullmatch(r"SC-20260509-[0-9A-F]{10}", a)
    assert cert["certificate_id_rule"] == "content"
    assert certificate_id(cert, "2026-05-09") == a
    same = copy.deepcopy(cert)
    same.update(issued_utc="2026-05-09T23:59:59Z", software={"station": "9.9"},
                station_version="9.9")
    same["calibration"].update(file="calibration.json", file_sha256="0" * 64)
    assert certificate_id(same, "2026-05-09") == a
    assert certificate_id(cert, "2026-05-10") != a
    for change in ({"validation": {"n_poses": 30}},
                   {"identity": {**cert["identity"], "operator": "Someone Else"}},
                   {"calibration": {**cert["calibration"], "digest": "cd" * 32}},
                   {"acceptance": {**cert["acceptance"], "verdict": "PASS"}},
                   {"provenance": {**cert["provenance"], "session_sha256": "cd" * 32}}):
        assert certificate_id({**cert, **change}, "2026-05-09") != a, change


def test_digest_covers_everything_but_itself(cert):
    doc = copy.deepcopy(cert)
    doc["pdf_sha256"] = "0" * 64
    digest = content_digest(doc)
    doc["digest_sha256"] = digest
    assert content_digest(doc) == digest
    doc["identity"]["operator"] = "Someone Else"
    assert content_digest(doc) != digest


def test_settings_round_trip():
    assert settings_from_json(json.loads(json.dumps(settings_json(FAST)))) == FAST


# ----------------------------------------------------------------- content


def test_certificate_validates_against_the_schema(cert):
    doc = dict(cert, pdf_sha256="0" * 64)
    doc["digest_sha256"] = content_digest(doc)
    validate_certificate(doc)
    assert schema_errors(json.loads(json.dumps(doc))) == []


def test_identity_and_provenance(cert, session):
    assert cert["identity"]["robot"] == session.identity["robot"]
    assert cert["identity"]["indicator"]["register_map"]["modbus"]["register"] == 7000
    prov = cert["provenance"]
    assert prov["session_sha256"] == SHA and prov["n_poses"] == 120 and prov["n_planned"] == 121
    assert prov["missing_plan_indices"] == [120]
    assert prov["time_span"] == {"start_utc": "2026-05-09T07:35:25Z",
                                 "end_utc": "2026-05-09T07:55:17Z", "duration_s": 1192.0}
    assert prov["flags"] == {"RETRIED": 1}
    assert [e["kind"] for e in prov["skipped"]] == ["skipped"]
    assert prov["skipped"][0]["reason"].startswith("plan pose 120: rejected 3 times")
    assert prov["skipped"][0]["time_utc"] == "2026-05-09T07:57:05Z"
    assert [e["reason"] for e in prov["rejected_attempts"]] == [
        "plan pose 12: joints moved 0.3 deg"]
    assert prov["event_counts"] == {"create": 1, "reject": 1, "skipped": 1}
    assert [o["row"] for o in prov["outliers"]] == [OUTLIER_ROW]
    assert prov["outliers"][0]["plan_index"] == OUTLIER_ROW
    assert prov["outliers"][0]["residual_mm"] < -3.0  # predicted - measured, measured +4 mm
    assert cert["certificate_id"] == certificate_id(cert, "2026-05-09")
    assert cert["issued_utc"] == "2026-05-09T07:35:25Z"


def test_results_method_and_acceptance(cert, calibration):
    res, method, acc = cert["results"], cert["method"], cert["acceptance"]
    assert res["n_poses_used"] == 119
    assert res["metrics"]["cv"]["rmse_mm"] == round_figure(calibration.metrics["cv"]["rmse_mm"],
                                                          "length_mm")
    residuals = res["residuals_mm"]
    assert len(residuals["before"]) == len(residuals["after"]) == len(residuals["cv"]) == 120
    assert residuals["cv"][OUTLIER_ROW] is None
    assert sum(v is None for v in residuals["cv"]) == 1
    names = [p["name"] for p in res["parameters"]]
    assert len(names) == 31 and method["n_parameters"] == 31
    held = {h["name"] for h in method["held_at_nominal"]}
    assert held and held.isdisjoint(method["identified"])
    assert set(method["identified"]) | held == set(names)
    tolerances = {p["name"]: p["prior_sigma"] for p in calibration.to_json()["parameters"]}
    for p in res["parameters"]:
        if p["identified"]:
            assert p["sigma"] is not None and p["reason"] == ""
            assert p["significant"] == (abs(p["deviation"]) >= 2 * p["sigma"])
        else:
            assert p["sigma"] is None and p["significant"] is None and p["reason"]
            assert p["deviation"] == 0.0
        if not p["identified"]:
            assert p["plausible"] is None
        else:
            prior = tolerances[p["name"]]  # CAL.json's prior_sigma (the robot's tolerances)
            assert p["prior_sigma"] == pytest.approx(prior, rel=1e-3)
            assert p["plausible"] == (abs(p["deviation"]) <= 5 * prior)
    assert res["anchor_mm"]["position"] == [round_figure(v, "length_mm")
                                            for v in calibration.values[24:27]]
    assert method["settings"] == settings_json(FAST)
    assert method["condition_number"] > 1
    assert acc["value_mm"] == res["metrics"]["cv"]["rmse_mm"]
    # an unregularised fit of the RobotCali poses moves most kinematic parameters far
    # beyond their tolerance: FAIL, whatever the cable RMSE says; no validation attached
    assert acc["threshold_mm"] == 0.3 and acc["verdict"] == "FAIL"
    assert acc["failed"] == ["parameters"] and acc["incomplete"] == ["validation", "adequacy"]
    coverage = cert["provenance"]["joint_coverage"]
    assert [c["joint"] for c in coverage] == ["q1", "q2", "q3", "q4", "q5", "q6"]
    assert coverage[0]["limit_min_deg"] == -165.0 and 0 < coverage[0]["coverage_percent"] < 100


def test_verdict_fails_above_the_threshold(session, calibration):
    doc = build_certificate(session, SessionFile("m.h5", SHA, 1), calibration, FAST, 0.05,
                            ISSUED)
    assert doc["acceptance"]["verdict"] == "FAIL" and doc["acceptance"]["threshold_mm"] == 0.05
    assert doc["acceptance"]["failed"] == ["parameters", "cv_rmse"]  # each failed rule named


def rules(doc) -> dict:
    return {r["id"]: r["held"] for r in doc["acceptance"]["rules"]}


def test_verdict_passes_with_identity_and_a_good_validation(session, tame):
    good = {"compensated": {"rmse_mm": 0.02}, "n_poses": 30}
    doc = build_certificate(session, SessionFile("m.h5", SHA, 1), tame, FAST, 0.3,
                            ISSUED, validation=good)
    assert doc["acceptance"]["verdict"] == "PASS", doc["acceptance"]
    assert rules(doc) == {"identity": True, "parameters": True, "cv_rmse": True,
                          "validation": True, "adequacy": True}
    assert doc["validation"] == good and "validation" in doc["uncertainty"]
    bad = {"compensated": {"rmse_mm": 0.5}, "n_poses": 30}
    doc = build_certificate(session, SessionFile("m.h5", SHA, 1), tame, FAST, 0.3,
                            ISSUED, validation=bad)
    assert doc["acceptance"]["verdict"] == "FAIL" and doc["acceptance"]["failed"] == [
        "validation"]


def test_verdict_incomplete_names_the_missing_identity(session, tame):
    identity = copy.deepcopy(session.identity)
    identity["robot"]["serial"] = ""
    identity["operator"] = ""
    anonymous = dataclasses.replace(session, identity=identity)
    doc = build_certificate(anonymous, SessionFile("m.h5", SHA, 1), tame, FAST, 0.3,
                            ISSUED, validation={"compensated": {"rmse_mm": 0.02}})
    acc = doc["acceptance"]
    assert acc["verdict"] == "INCOMPLETE" and acc["incomplete"] == ["identity"]
    detail = next(r["detail"] for r in acc["rules"] if r["id"] == "identity")
    assert "robot serial" in detail and "operator" in detail and "controller" not in detail


def test_verdict_fails_naming_a_parameter_beyond_five_prior_sigmas(session, tame):
    far = copy.deepcopy(tame)
    k = far.layout.names.index("a2")
    far.values[k] = 5.5 * FALLBACK_PRIOR_MM  # 5.5 prior sigmas from nominal (mm)
    doc = build_certificate(session, SessionFile("m.h5", SHA, 1), far, FAST, 0.3, ISSUED,
                            validation={"compensated": {"rmse_mm": 0.02}})
    acc = doc["acceptance"]
    assert acc["verdict"] == "FAIL" and acc["failed"] == ["parameters"]
    detail = next(r["detail"] for r in acc["rules"] if r["id"] == "parameters")
    assert "a2" in detail, detail


def test_uncertainty_budget_combines_the_given_components(session, calibration, cert):
    budget = cert["uncertainty"]["cv_rmse"]
    names = [c["component"] for c in budget["components"]]
    assert names == ["sensor accuracy", "readout resolution", "sample spread", "model fit"]
    # the memory session gives no sensor accuracy or resolution: a lower bound, said so
    assert budget["not_given"] == ["sensor accuracy", "readout resolution"]
    spread = 0.01 / math.sqrt(5)
    n = calibration.cv_residuals_mm.shape[0]
    fit = calibration.metrics["cv"]["rmse_mm"] / math.sqrt(2 * n)
    assert budget["expanded_mm"] == pytest.approx(2 * math.hypot(spread, fit), abs=2e-4)
    identity = copy.deepcopy(session.identity)
    identity["sensor"].update(accuracy_mm="0.05", resolution_mm="0.01")
    given = dataclasses.replace(session, identity=identity)
    doc = build_certificate(given, SessionFile("m.h5", SHA, 1), calibration, FAST, 0.3, ISSUED)
    full = doc["uncertainty"]["cv_rmse"]
    assert full["not_given"] == []
    expected = 2 * math.sqrt((0.05 / math.sqrt(3)) ** 2 + 0.01**2 / 12 + spread**2 + fit**2)
    assert full["expanded_mm"] == pytest.approx(expected, abs=2e-4)


def test_envelope_states_the_joint_ranges(cert, session):
    env = cert["envelope"]
    q = np.delete(session.poses.joints_deg, OUTLIER_ROW, axis=0)
    assert [c["joint"] for c in env["joints"]] == ["q1", "q2", "q3", "q4", "q5", "q6"]
    assert env["joints"][1]["min_deg"] == round_figure(float(q[:, 1].min()), "joint_deg")
    assert f"q2 {env['joints'][1]['min_deg']:.2f} .. {env['joints'][1]['max_deg']:.2f} deg" in \
        env["text"]


def test_bad_threshold_and_pose_count_are_errors(session, calibration):
    with pytest.raises(StationError, match="accept-rmse"):
        build_certificate(session, SessionFile("m.h5", SHA, 1), calibration, FAST, -1, ISSUED)
    other = calibrate(session.pose_data().subset(np.arange(100)), FAST)
    with pytest.raises(StationError, match="100 poses"):
        build_certificate(session, SessionFile("m.h5", SHA, 1), other, FAST, 0.3, ISSUED)


def test_schema_rejects_broken_certificates(cert):
    doc = dict(cert, pdf_sha256="0" * 64, digest_sha256="1" * 64)
    broken = copy.deepcopy(doc)
    del broken["acceptance"]["verdict"]
    assert any("verdict" in e for e in schema_errors(broken))
    broken = copy.deepcopy(doc)
    broken["acceptance"]["verdict"] = "MAYBE"
    assert schema_errors(broken)
    broken = copy.deepcopy(doc)
    broken["provenance"]["session_sha256"] = "xyz"
    assert any("session_sha256" in e for e in schema_errors(broken))
    with pytest.raises(StationError, match="not a valid certificate"):
        validate_certificate(broken)


# ----------------------------------------------------------------- compare


def test_compare_equal_is_empty(cert):
    assert compare(cert, json.loads(json.dumps(cert))) == []
    assert count_figures(cert) > 400


def test_compare_names_each_changed_figure(cert):
    other = copy.deepcopy(cert)
    other["results"]["metrics"]["cv"]["rmse_mm"] += 0.0001
    a1 = next(p for p in other["results"]["parameters"] if p["name"] == "a1")
    a1["deviation"] += 0.0001
    lines = compare(cert, other)
    assert len(lines) == 2
    assert lines[0].startswith("results.metrics.cv.rmse_mm: certificate ")
    assert lines[1].startswith("results.parameters[a1].deviation: certificate ")


def test_compare_reports_a_residual_list_in_one_line(cert):
    other = copy.deepcopy(cert)
    after = other["results"]["residuals_mm"]["after"]
    after[17] += 0.5
    after[40] -= 0.5
    lines = compare(cert, other)
    assert lines == [
        f"results.residuals_mm.after: 2 of 120 values differ (first [17]: certificate "
        f"{json.dumps(cert['results']['residuals_mm']['after'][17])}, session gives "
        f"{json.dumps(after[17])})"
    ]


def test_compare_ignores_software_and_file_name_but_not_types(cert):
    other = copy.deepcopy(cert)
    other["software"]["numpy"] = "0.0"
    other["provenance"]["session_file"] = "renamed.h5"
    assert compare(cert, other) == []
    other["provenance"]["session_complete"] = 1  # not a bool any more
    assert compare(cert, other) == ["provenance.session_complete: certificate true, session "
                                    "gives 1"]


def test_register_map_text():
    assert register_map_text({}) == "-"
    text = register_map_text({"device": {"name": "lumel-n31u", "description": "long"},
                              "modbus": {"unit": 1, "register": 7000}})
    assert text == "lumel-n31u: modbus.unit=1, modbus.register=7000"
