"""The typed session config reads every layout written so far, and one rule picks the
geometry identification uses."""

from __future__ import annotations

import dataclasses
import json

import pytest

from station.config.cell import load_config
from station.config.session import SessionConfig, SimRun
from station.errors import StationError
from station.run.geometry import identification_geometry
from tests.conftest import FIXTURES

REAL_CELL = FIXTURES / "cells" / "irb120-cell.toml"


def cli_layout(cell) -> dict:
    """What `station collect` wrote before SessionConfig (recordings/sim_irb120_seed0.h5)."""
    return {"cell": cell.to_json(), "sim": {"seed": 3, "faults": "none", "time_scale": 0.01},
            "mode": "unattended", "plan_file": "/tmp/plan.csv",
            "collect": {"n_samples": 20, "min_samples": 10, "cable_range_mm": [100.0, 1000.0]}}


def test_the_cli_layout_is_read_with_its_cell_sim_and_mode():
    cell = load_config(None)
    config = SessionConfig.from_json(json.loads(json.dumps(cli_layout(cell))))
    assert config.layout == "cli" and config.records_sim
    assert config.cell == cell
    assert config.sim == SimRun(seed=3, faults="none", time_scale=0.01)
    assert config.mode == "unattended" and config.plan_file == "/tmp/plan.csv"
    assert config.collect.n_samples == 20 and config.collect.cable_range_mm == (100.0, 1000.0)


def test_the_tui_flat_layout_is_read_as_a_cell_without_sim_or_mode():
    cell = load_config(REAL_CELL)
    doc = json.loads(json.dumps(cell.to_json()))  # what the TUI stored: the cell, flat
    config = SessionConfig.from_json(doc)
    assert config.layout == "tui-flat" and not config.records_sim
    assert config.cell == cell and config.cell.geometry.hook_mm == (25.0, 0.0, 45.0)
    assert config.sim is None and config.mode == ""  # its [sim] section is not a sim run


def test_an_import_has_no_cell():
    doc = {"source": {"kind": "csv-import", "file": "a.csv", "sha256": "00"}}
    config = SessionConfig.from_json(doc)
    assert config.layout == "import" and config.cell is None
    assert config.source == doc["source"]
    assert config.to_json() == doc


def test_the_written_layout_round_trips():
    cell = load_config(REAL_CELL)
    config = SessionConfig(cell=cell, sim=None, mode="attended", plan_file="p.csv",
                           collect=cell.collect_settings(), station_version="0.1.0")
    again = SessionConfig.from_json(json.loads(json.dumps(config.to_json())))
    assert again == dataclasses.replace(config, layout="run")
    assert set(config.to_json()) >= {"cell", "sim", "mode", "plan_file", "collect"}


def test_a_broken_stored_config_is_one_error_naming_the_session():
    with pytest.raises(StationError, match="S.h5.*geometry"):
        SessionConfig.from_json({"cell": {"geometry": {"hook_mm": "far"}}}, "S.h5")
    with pytest.raises(StationError, match="S.h5.*mode"):
        SessionConfig.from_json({"cell": {}, "mode": "sleepwalking"}, "S.h5")


@pytest.mark.parametrize("doc", [
    "cli", "tui",
])
def test_identification_takes_the_hook_and_robot_from_the_sessions_cell(doc):
    cell = load_config(REAL_CELL)
    stored = cli_layout(cell) if doc == "cli" else cell.to_json()
    geometry = identification_geometry(SessionConfig.from_json(stored))
    assert geometry.hook_mm == (25.0, 0.0, 45.0) and geometry.robot == "irb120"
    assert "session's cell" in geometry.describe()


def test_hook_given_overrides_and_data_without_a_cell_gets_the_default():
    cell = load_config(REAL_CELL)
    given = identification_geometry(SessionConfig.from_json(cli_layout(cell)),
                                    hook_mm=(1.0, 2.0, 3.0))
    assert given.hook_mm == (1.0, 2.0, 3.0) and given.hook_origin == "--hook"
    default = identification_geometry(None)
    assert default.hook_mm == (0.0, 0.0, 0.0) and "default" in default.describe()
    imported = identification_geometry(SessionConfig.from_json({"source": {"kind": "x"}}))
    assert imported.hook_mm == (0.0, 0.0, 0.0)


def test_sigma_given_overrides_only_that_sigma_and_reaches_the_settings():
    from station.identify.prior import GeometrySigma

    cell = load_config(REAL_CELL)
    g = cell.geometry
    geometry = identification_geometry(SessionConfig.from_json(cli_layout(cell)))
    assert geometry.sigma == GeometrySigma.from_geometry(g)
    given = geometry.with_sigma(anchor_mm=3.0, cable_zero_mm=None)
    assert given.sigma == GeometrySigma(3.0, g.hook_sigma_mm, g.cable_zero_sigma_mm)
    settings = given.settings(method="lm", model="cartesian", cv_folds=0, prior="none")
    assert settings.geometry_sigma == given.sigma
    assert (settings.hook_mm, settings.robot) == (geometry.hook_mm, geometry.robot)
    assert (settings.method, settings.model, settings.cv_folds, settings.prior) == \
        ("lm", "cartesian", 0, "none")
