r"""The joint angles to command when a calibration has joint term families (compliance, backlash).

The calibrated inverse kinematics (`calibrated_ik`) gives the link angles q_link that put
the TCP on target. With joint families the links sit at q_link = q + dq(q) for the
commanded (motor) angles q (`station.model.terms`: the compliance of joints 2, 3 and 5
under the loads the calibration recorded, the lost motion of a joint approached from
below), so the command solves q = q_link - dq(q), by fixed-point iteration from q_link:
dq changes by |d dq / dq| ~ 1e-4 of a change in q, so each round gains four digits and
FIXED_POINT_ROUNDS rounds reach round-off. The loads are the calibration's (its payload
and the cable's pull at the length its model predicts); every joint is taken to approach
its target from below (moving up), as the calibration's collection did with a fixed
approach, and the compensated targets must be approached the same way.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from station.model.data import PoseData
from station.model.terms.model import TermModel, cable_model

FIXED_POINT_ROUNDS = 4


def has_joint_terms(calibration: Any) -> bool:
    terms = getattr(calibration, "terms", None)
    return terms is not None and terms.has_joint_terms


def commanded_joints_rad(calibration: Any, link_rad: np.ndarray) -> np.ndarray:
    """Motor angles q (N, 6) rad whose links reach `link_rad` (N, 6) (module docstring)."""
    link = np.atleast_2d(np.asarray(link_rad, float))
    if not has_joint_terms(calibration) or link.shape[0] == 0:
        return link.copy()
    values = calibration.values
    q = link.copy()
    ones = np.ones_like(link)
    for _ in range(FIXED_POINT_ROUNDS):
        joints_deg = np.degrees(q)
        rigid = PoseData(joints_deg, np.ones(q.shape[0]), approach=ones)
        length = cable_model(calibration.layout, rigid, "joints", calibration.terms).predict(
            values)  # the cable's pull there (the joints model: no controller positions)
        data = PoseData(joints_deg, length, approach=ones)
        model = TermModel(calibration.layout, data, "joints", calibration.terms)
        q = link - model.joint_offsets_rad(values)
    return q


def terms_note(calibration: Any) -> str:
    """One sentence for the compensated targets: what the joint families compensate and
    the approach they assume ("" without joint families)."""
    if not has_joint_terms(calibration):
        return ""
    terms = calibration.terms
    parts = []
    if "compliance" in terms.families:
        loads = terms.loads
        pull = "the cable's pull" if any(loads.cable_force_n) else "no cable"
        parts.append(f"joint compliance under gravity, a {loads.payload_kg:g} kg payload and "
                     f"{pull} (the calibration's loads)")
    if "backlash" in terms.families:
        parts.append("lost motion")
    return ("compensated for " + " and ".join(parts) + "; approach every target from below "
            "on every joint (moving up), as the calibration assumes")
