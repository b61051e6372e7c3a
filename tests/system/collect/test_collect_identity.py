"""A collection on the virtual cell stores the cell's [identity] (serials, models, controller,
operator) in the session, and the command line's operator overrides the config's."""

from __future__ import annotations

import dataclasses

import pytest

from station.config.cell import load_config
from station.plan.design import make_plan
from station.run.collection import CollectRequest, SimRequest, collect_session
from station.session import read_session
from tests.conftest import FIXTURES

pytestmark = pytest.mark.system

N_POSES = 3


@pytest.mark.parametrize("given, stored", [("", "Config Operator"), ("J. Doe", "J. Doe")])
def test_collect_writes_the_configured_identity_into_the_session(tmp_path, given, stored):
    config = load_config(FIXTURES / "cells" / "sim.toml")
    config = dataclasses.replace(
        config, identity=dataclasses.replace(config.identity, operator="Config Operator"))
    plan = make_plan(config.plan_settings(n=30, seed=2), compare_random=False).joints_deg
    out = tmp_path / "s.h5"
    outcome = collect_session(
        CollectRequest(cell=config, plan_joints_deg=plan[:N_POSES], operator=given,
                       sim=SimRequest(seed=2, time_scale=0.01)), out)
    assert outcome.complete

    ident = read_session(out).identity
    assert ident["robot"] == {"model": "irb120", "serial": "virtual-0",
                              "controller": "virtual IRC5", "robotware": "6"}
    assert ident["sensor"] == {"model": "virtual drawstring sensor", "serial": "virtual-0",
                               "accuracy_mm": "0.02", "resolution_mm": "0.001",
                               "calibration_ref": "virtual calibration VC-0",
                               "calibration_due": "2099-12-31"}
    assert ident["environment"] == {"ambient_temperature_c": "20.0"}
    assert ident["indicator"]["model"] == "virtual indicator"
    assert ident["indicator"]["serial"] == "virtual-0"
    assert ident["indicator"]["register_map"]["name"] == "generic-float32"
    assert ident["operator"] == stored
