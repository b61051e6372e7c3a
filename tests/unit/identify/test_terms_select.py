"""`--terms auto` on synthetic data: the evidence keeps compliance when the robot bends,
keeps nothing when it does not, and the model it keeps is adequate where the geometric
one is not. A block of poses after a moved hook is found or said inadequate."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.config.cell import FIXTURES_DIR, load_config
from station.config.session import SessionConfig
from station.identify.calibrate import calibrate
from station.model.data import PoseData
from station.model.terms.statics import Loads
from station.plan.design import candidate_pool
from station.robots import load_robot
from station.run.geometry import identification_geometry
from station.sim.cell import quantize
from station.sim.errors import RealErrors
from station.sim.truth import make_truth

CONFIG = load_config(FIXTURES_DIR / "cells" / "sim-real.toml")
ROBOT = load_robot("irb120")
NOISE_MM = 0.0045  # a 20-sample mean of 0.02 mm readings


def compliance_only(scale: float) -> RealErrors:
    g = CONFIG.geometry
    loads = Loads(ROBOT.masses, g.payload_kg, g.payload_com_mm, g.cable_force_n,
                  g.cable_range_mm)
    return RealErrors(scale / ROBOT.stiffness_nm_per_rad, loads, np.zeros(6), 0.0,
                      np.zeros((3, 3)), 0.0, 0.0)


def synthetic(errors: RealErrors | None, seed: int, n: int = 90) -> PoseData:
    g = CONFIG.geometry
    truth = make_truth(seed, g.anchor_mm, g.hook_mm, g.cable_zero_mm, ROBOT, errors)
    q = candidate_pool(CONFIG.plan_settings(n=n, seed=seed), n, np.random.default_rng(seed))
    rng = np.random.default_rng(seed + 1)
    length = truth.length_mm(q) + rng.normal(0.0, NOISE_MM, n)
    return PoseData(quantize(q, 0.01), length, quantize(truth.controller_flange_mm(q), 0.01),
                    source="synthetic")


def settings(**changes):
    session = SessionConfig(cell=CONFIG, collect=CONFIG.collect, mode="unattended")
    geometry = identification_geometry(session)
    return geometry.settings(model="cartesian", cv_folds=0, sensor_sigma_mm=NOISE_MM,
                             sensor_sigma_source="synthetic", **changes)


@pytest.mark.parametrize("seed", [0, 1])
def test_the_evidence_keeps_compliance_when_the_robot_bends(seed):
    cal = calibrate(synthetic(compliance_only(1.0), seed), settings())
    terms = cal.report.terms
    assert terms["families"] == ["compliance"], terms["selection"]["comparison"]
    first = {tuple(row["families"]): row["gain"] for row in terms["selection"]["comparison"]}
    assert first[("compliance",)] > 10 * terms["selection"]["threshold"]
    assert cal.report.adequacy["adequate"]
    geometric = calibrate(synthetic(compliance_only(1.0), seed), settings(terms=()))
    assert not geometric.report.adequacy["adequate"]
    names = cal.names
    assert [n for n in names if n.startswith("compliance")] == ["compliance_q2",
                                                                "compliance_q3",
                                                                "compliance_q5"]


@pytest.mark.parametrize("seed", [0, 1])
def test_the_evidence_keeps_nothing_on_a_stiff_robot(seed):
    cal = calibrate(synthetic(None, seed), settings())
    terms = cal.report.terms
    assert terms["families"] == [], terms["selection"]["comparison"]
    assert all(row["gain"] <= terms["selection"]["threshold"]
               for row in terms["selection"]["comparison"])
    assert cal.report.adequacy["adequate"]
    assert cal.to_json()["terms"]["families"] == []
    factors = cal.report.prior["scale"]["factors"]
    assert set(factors) == {"lengths", "angles"}


def test_a_hook_moved_after_half_the_poses_is_found_or_said_inadequate():
    data = synthetic(None, 2, n=100)
    g = CONFIG.geometry
    truth = make_truth(2, g.anchor_mm, g.hook_mm, g.cable_zero_mm, ROBOT)
    moved = dataclasses.replace(truth, values=truth.values.copy())
    moved.values[27:30] += np.array([2.0, -2.0, 1.0])  # 3 mm
    q = data.joints_deg
    length = data.length_mm.copy()
    length[50:] += moved.length_mm(q[50:]) - truth.length_mm(q[50:])
    cal = calibrate(dataclasses.replace(data, length_mm=length), settings())
    blocks = cal.report.outlier_blocks
    assert blocks or not cal.report.adequacy["adequate"]
    from station.certificate.verdict import judge

    verdict = judge({}, {}, [], 0.01, 0.3, {"compensated": {"rmse_mm": 0.01}},
                    cal.report.adequacy, blocks)
    assert verdict["verdict"] != "PASS" and "adequacy" in verdict["failed"]


def test_forward_selection_skips_a_family_the_poses_are_too_few_for():
    """A session of 30 poses cannot fit compliance's parameters beside the geometry: the
    candidate is listed as too few poses and never kept, and the others still compete."""
    from station.identify.term_select import THRESHOLD, forward_selection

    scores = {("backlash",): 10.0 + 2 * THRESHOLD}

    def fit_of(families, start):
        if "compliance" in families:
            return None
        return scores.get(families, 0.0), families

    chosen, table, best = forward_selection(("compliance", "backlash"), (10.0, ()), fit_of)
    assert chosen == ("backlash",) and best == ("backlash",)
    skipped = [row for row in table if row["score"] is None]
    assert skipped and all("compliance" in row["families"] and not row["kept"]
                           for row in skipped)
    assert forward_selection(("compliance",), (1.0, "geometric"), fit_of)[0] == ()
