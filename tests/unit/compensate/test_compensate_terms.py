"""Compensation with joint term families: the commanded joints bend and lag (compliance,
lost motion) to the link angles that put the calibrated hook on the intended point."""

from __future__ import annotations

import numpy as np

from station.compensate.apply import compensate
from station.compensate.frames import Tool
from station.compensate.rapid import module_text
from station.compensate.targets import JOINT_COLUMNS, Targets
from station.model.data import PoseData
from station.model.kinematics import Geometry, forward_position_mm
from station.model.parameters import HOOK, N_PARAMETERS
from station.model.terms.model import TermModel
from tests.unit.identify.test_terms_select import compliance_only, settings, synthetic


def test_compensated_joints_reach_the_intended_point_on_the_bending_robot():
    from station.identify.calibrate import calibrate

    cal = calibrate(synthetic(compliance_only(1.0), 0, n=70),
                    settings(terms=("compliance", "backlash")))
    assert cal.terms.families == ("compliance", "backlash")
    cal.values[N_PARAMETERS + cal.terms.slice_of("backlash").start] = np.radians(0.01)
    rng = np.random.default_rng(1)
    q = synthetic(None, 0, n=70).joints_deg[rng.choice(70, 8, replace=False)]
    targets = Targets("test", "joints", [f"p{k}" for k in range(8)], JOINT_COLUMNS,
                      [[repr(float(v)) for v in row] for row in q], joints_deg=q)
    hook = cal.values[HOOK]
    tool = Tool.from_dh(hook, cal.layout.robot.tool0_rz_rad, "hook")
    result = compensate(cal, targets, tool)
    assert result.converged.all()
    intended = forward_position_mm(np.radians(q), Geometry.nominal(cal.layout.robot, hook))
    # where the commanded joints put the calibrated hook: links = commanded + dq(commanded),
    # dq under the calibration's loads with the cable's pull at the length there
    ones = np.ones((8, 6))
    rough = TermModel(cal.layout, PoseData(result.corrected_deg, np.ones(8), approach=ones),
                      "joints", cal.terms).predict(cal.values)
    model = TermModel(cal.layout, PoseData(result.corrected_deg, rough, approach=ones),
                      "joints", cal.terms)
    reached = model.hook_positions_mm(cal.values)
    assert np.max(np.linalg.norm(reached - intended, axis=1)) < 1e-6
    # the joints differ from a compensation that ignores the joint terms
    rigid_offsets = model.joint_offsets_rad(cal.values)
    assert np.max(np.abs(rigid_offsets)) > 1e-5
    assert "approach every target from below" in result.terms_note
    text = module_text(result, calibration_digest="0" * 64, robot_serial="x",
                       robot_model="IRB 120", calibration_name="cal.json")
    assert "lost motion" in text and "temperature is not compensated" in text
