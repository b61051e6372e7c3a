"""No correction a real robot could not need: implausible targets, the parameters rule on a
calibration, and the envelope holding the poses a calibration was measured on."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.compensate.apply import compensate
from station.compensate.frames import Tool
from station.compensate.plausibility import (
    ImplausibleCalibration,
    calibration_refusal,
    check_calibration,
)
from station.compensate.rapid import module_text
from station.compensate.targets import JOINT_COLUMNS, Targets
from station.model.envelope import Envelope
from station.model.plausibility import PRIOR_SIGMAS, beyond_prior, judged
from station.robots import PlausibleCorrection, load_robot
from tests.compensation import truth_calibration

ROBOT = load_robot("irb120")


def _targets(joints_deg: list[list[float]], names: list[str] | None = None) -> Targets:
    q = np.asarray(joints_deg, float)
    names = names or [f"t{k}" for k in range(len(q))]
    return Targets("t.csv", "joints", names, JOINT_COLUMNS,
                   [[repr(v) for v in row] for row in q], joints_deg=q)


def _module(result) -> str:
    return module_text(result, calibration_digest="0" * 64, robot_serial="virtual-0",
                       robot_model=ROBOT.model, calibration_name="cal.json")


def test_the_robot_file_states_the_plausible_correction():
    limit = ROBOT.plausible_correction
    assert limit is not None and (limit.flange_mm, limit.joint_deg) == (5.0, 3.0)


def test_a_flange_correction_beyond_the_limit_is_implausible_and_not_written():
    # the truth's corrections here: 0.38 mm at home, 1.0-1.3 mm at p10, all joints < 0.3 deg
    targets = _targets([[0, 0, 0, 0, 30, 0], [10, 20, -30, 40, -50, 60]], ["home", "p10"])
    limit = PlausibleCorrection(flange_mm=0.8, joint_deg=10.0)
    result = compensate(truth_calibration(0), targets, Tool.flange(), limit=limit)
    assert result.correction_mm[0] < 0.8 < result.correction_mm[1]
    assert result.status == ["ok", "implausible"]
    assert result.compensated.tolist() == [True, False]
    (row, status, text), = result.problems
    assert (row, status) == (1, "implausible")
    assert f"the flange correction {result.correction_mm[1]:.3f} mm (limit 0.8 mm)" in text
    module = _module(result)
    assert "CONST jointtarget jt_home" in module and "jt_p10" not in module
    assert "! not compensated: p10 (implausible)" in module


def test_a_joint_correction_beyond_the_limit_is_implausible_and_forced_with_a_comment():
    # near the wrist singularity (q5 = 3 deg) axes 4 and 6 trade: more than 1 deg each
    targets = _targets([[0, 0, 0, 0, 30, 0], [10, 20, -30, 40, 3, 60]], ["home", "wrist"])
    result = compensate(truth_calibration(0), targets, Tool.flange())
    assert result.status == ["ok", "implausible"]
    axis = int(np.argmax(np.abs(result.correction_deg[1])))
    assert abs(result.correction_deg[1, axis]) > 1.0 and axis in (3, 5)
    said = {(r, s): t for r, s, t in result.problems}
    assert f"joint {axis + 1} correction {result.correction_deg[1, axis]:+.3f} deg " \
           "(limit 3 deg)" in said[(1, "implausible")]
    assert "jt_wrist" not in _module(result)
    forced = compensate(truth_calibration(0), targets, Tool.flange(), force=True)
    assert forced.status == ["ok", "implausible"] and forced.compensated.all()
    lines = _module(forced).splitlines()
    comment = next(k for k, line in enumerate(lines) if "! wrist implausible" in line)
    assert "(written with --force)" in lines[comment]
    assert f"joint {axis + 1} correction" in lines[comment]
    assert lines[comment + 1].startswith("    CONST jointtarget jt_wrist := ")
    assert any("1 implausible target(s) written with --force" in line for line in lines)


def _planted(deviation_mm: float):
    """The truth (seed 0) with a2 off by `deviation_mm`, a prior sigma of 0.5 mm (and
    0.5 rad) on the kinematic parameters, a wide one on the cell's."""
    cal = truth_calibration(0)
    values = cal.values.copy()
    values[cal.names.index("a2")] += deviation_mm
    prior = np.full(values.shape, 1e6)
    prior[:24] = 0.5
    return dataclasses.replace(cal, values=values, prior_sigma=prior)


def test_a_calibration_beyond_its_prior_is_refused_unless_forced():
    assert calibration_refusal(_planted(0.0)) == ""
    bad = _planted(20.0)
    refusal = calibration_refusal(bad)
    assert refusal.startswith(f"1 parameter(s) beyond {PRIOR_SIGMAS:g} prior sigmas")
    assert "a2 +" in refusal and "(limit 2.5 mm)" in refusal
    with pytest.raises(ImplausibleCalibration) as raised:
        check_calibration(bad, "cal.json", force=False)
    message = str(raised.value)
    assert message.startswith("cal.json: refused: 1 parameter(s)")
    assert "recalibrate" in message and "--force" in message and "\n" not in message
    assert raised.value.exit_code == 1
    assert check_calibration(bad, "cal.json", force=True) == refusal


def test_the_certificate_and_compensate_share_one_parameters_rule():
    from station.certificate import verdict

    assert verdict.beyond_prior is beyond_prior and verdict.PRIOR_SIGMAS == PRIOR_SIGMAS
    records = [{"name": "a2", "identified": True, "deviation": 2.6, "prior_sigma": 0.5},
               {"name": "d3", "identified": True, "deviation": -2.5, "prior_sigma": 0.5},
               {"name": "a6", "identified": False, "deviation": 9.0, "prior_sigma": 0.5},
               {"name": "x", "identified": True, "deviation": 9.0, "prior_sigma": None}]
    flagged = [judged(r) for r in records]
    assert [r["plausible"] for r in flagged] == [False, True, None, None]
    assert [r["name"] for r in beyond_prior(flagged)] == ["a2"]


def test_the_module_header_names_a_forced_calibration_refusal():
    bad = _planted(20.0)
    refusal = check_calibration(bad, "cal.json", force=True)
    result = compensate(bad, _targets([[0, 0, 0, 0, 30, 0]]), Tool.flange(), force=True,
                        calibration_refusal=refusal)
    header = [line for line in _module(result).splitlines() if "CALIBRATION REFUSED" in line]
    assert header == [f"    ! CALIBRATION REFUSED, written with --force: {refusal}"]


def test_the_poses_a_calibration_was_measured_on_are_inside_its_envelope():
    """The envelope holds the measured joints (what the controller commanded); the check
    is on the target's joints, not on the corrected ones, which differ by the correction:
    here axis 4 was held nearly fixed (a 0.25 deg margin) and its zero is off by 0.8 deg."""
    rng = np.random.default_rng(0)
    measured = np.column_stack([rng.uniform(-40, 40, 30), rng.uniform(-10, 30, 30),
                                rng.uniform(-40, 20, 30), np.full(30, 10.0),
                                rng.uniform(40, 80, 30), rng.uniform(-60, 60, 30)])
    envelope = Envelope.from_joints(measured)
    cal = truth_calibration(0, envelope=envelope)
    values = cal.values.copy()
    values[cal.names.index("theta4")] += np.radians(0.8)
    cal = dataclasses.replace(cal, values=values)
    result = compensate(cal, _targets(measured.tolist()), Tool.flange(),
                        limit=PlausibleCorrection(flange_mm=5.0, joint_deg=2.0))
    assert np.all(np.abs(result.correction_deg[:, 3]) > 0.5)  # beyond the axis-4 margin
    assert not envelope.contains(result.corrected_deg).any()  # where the old check looked
    assert result.in_envelope.all()
    assert "outside_envelope" not in result.status
