"""A resume that is refused changes nothing: the session file stays byte-identical."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from station.cli import main
from station.config.cell import load_config
from station.config.session import SessionConfig, SimRun
from station.plan.design import write_plan
from station.session import SessionWriter
from tests.conftest import FIXTURES

pytestmark = pytest.mark.system

PLAN = np.array([[0.0, -10.0, 10.0, 0.0, 30.0, 0.0], [20.0, 0.0, 5.0, 10.0, 40.0, 5.0],
                 [-20.0, 10.0, -5.0, -10.0, 50.0, -5.0]])
REAL_CELL = FIXTURES / "cells" / "irb120-cell.toml"


def make_session(path, config: dict) -> bytes:
    writer = SessionWriter.create(path, {"operator": "T"}, config, PLAN)
    writer.close(complete=False)
    return path.read_bytes()


def sim_session_config() -> dict:
    return SessionConfig(cell=load_config(None), sim=SimRun(seed=3, time_scale=0.01),
                         mode="unattended", station_version="test").to_json()


@pytest.mark.parametrize("args, message", [
    ([], "collected on the virtual cell; resume it with --sim"),
    (["--sim", "--seed", "4"], "seed 3, not 4"),
    (["--config", str(REAL_CELL)], "collected on another cell"),
    (["--sim", "--plan", "{other_plan}"], "not the plan of"),
])
def test_a_refused_resume_leaves_the_file_byte_identical(tmp_path, capsys, args, message):
    path = tmp_path / "s.h5"
    before = make_session(path, sim_session_config())
    other = tmp_path / "other.csv"
    write_plan(PLAN[:2], other)
    args = [a.replace("{other_plan}", str(other)) for a in args]
    assert main(["collect", "--resume", "--out", str(path), *args]) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err, err
    assert path.read_bytes() == before


def test_a_session_without_a_cell_is_refused_untouched(tmp_path, capsys):
    path = tmp_path / "imported.h5"
    before = make_session(path, {"source": {"kind": "csv-import", "file": "x.csv"}})
    assert main(["collect", "--resume", "--out", str(path), "--sim"]) == 2
    assert "holds no cell configuration; give --config" in capsys.readouterr().err
    assert path.read_bytes() == before


def test_a_real_cell_session_refuses_the_virtual_cell(tmp_path, capsys):
    path = tmp_path / "real.h5"
    config = SessionConfig(cell=load_config(REAL_CELL), mode="unattended").to_json()
    before = make_session(path, config)
    assert main(["collect", "--resume", "--out", str(path), "--sim"]) == 2
    assert "collected on a real cell; resume it without --sim" in capsys.readouterr().err
    assert path.read_bytes() == before


def test_a_different_geometry_is_another_cell(tmp_path, capsys):
    cell = load_config(None)
    moved = dataclasses.replace(cell, geometry=dataclasses.replace(cell.geometry,
                                                                   anchor_mm=(500.0, 0.0, 0.0)))
    path = tmp_path / "s.h5"
    before = make_session(path, SessionConfig(cell=moved, sim=SimRun(seed=3)).to_json())
    sim_toml = FIXTURES / "cells" / "sim.toml"
    assert main(["collect", "--resume", "--out", str(path), "--sim", "--config",
                 str(sim_toml)]) == 2
    assert "anchor_mm" in capsys.readouterr().err
    assert path.read_bytes() == before


def test_the_tuis_old_flat_layout_passes_the_checks_and_a_device_error_still_changes_nothing(
        tmp_path, capsys):
    """A session the TUI wrote before SessionConfig (the cell flat at the top level) is the
    real cell it names; resuming it with that cell's file gets as far as the devices, and
    when they do not answer the file is as it was."""
    import json

    cell = load_config(REAL_CELL)
    cell = dataclasses.replace(cell, indicator=dataclasses.replace(cell.indicator,
                                                                   port="/dev/ttyNOPE0"))
    toml = tmp_path / "cell.toml"
    text = REAL_CELL.read_text().replace('port = "/dev/ttyUSB0"', 'port = "/dev/ttyNOPE0"')
    toml.write_text(text.replace("../indicators/", str(FIXTURES / "indicators") + "/"))
    path = tmp_path / "tui.h5"
    before = make_session(path, json.loads(json.dumps(cell.to_json())))
    assert main(["collect", "--resume", "--out", str(path), "--config", str(toml)]) == 2
    err = capsys.readouterr().err
    assert "ttyNOPE0" in err and "virtual cell" not in err, err
    assert path.read_bytes() == before
