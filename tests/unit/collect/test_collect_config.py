"""Cell configuration files: the shipped examples load, mistakes are one clear line."""

from __future__ import annotations

import pytest

from station.config.cell import config_from_json, load_config
from station.errors import StationError
from tests.conftest import FIXTURES

CELLS = FIXTURES / "cells"


@pytest.mark.parametrize("name", ["sim.toml", "irb120-cell.toml"])
def test_shipped_cells_load_and_round_trip_through_json(name):
    config = load_config(CELLS / name)
    assert config.joint_source == "egm"
    assert config.rws.password_env == "STATION_RWS_PASSWORD"
    assert config.register_map().name
    again = config_from_json(config.to_json())
    assert again.to_json() == config.to_json()
    assert config.collect_settings().cable_range_mm == config.geometry.cable_range_mm


def test_password_comes_from_the_named_environment_variable(monkeypatch):
    config = load_config(CELLS / "irb120-cell.toml")
    monkeypatch.delenv("STATION_RWS_PASSWORD", raising=False)
    assert config.rws.password() is None  # the driver's default then
    monkeypatch.setenv("STATION_RWS_PASSWORD", "s3cret")
    assert config.rws.password() == "s3cret"
    assert "s3cret" not in str(config.to_json())


@pytest.mark.parametrize(
    "text, message",
    [
        ('[rws]\npassword = "robotics"\n', "never put the password"),
        ("[rws]\nurl = 5\n", "expected a string"),
        ("[bogus]\n", "unknown section"),
        ("[collect]\nn_sample = 3\n", "unknown key"),
        ("[collect]\nn_samples = 2.5\n", "expected an integer"),
        ("[geometry]\nanchor_mm = [1, 2]\n", "expected 3 numbers"),
        ('[joints]\nsource = "serial"\n', "source must be"),
        ("[collect]\ncable_range_mm = [1, 2]\n", "belongs in"),
        ('[collect]\nrobust = "mode"\n', "median or trimmed"),
        ('[indicator]\nregister_map = "nope"\n', None),
        ("[sim]\ntime_scale = 0\n", "time_scale"),
        ("not toml ===", "not valid TOML"),
    ],
)
def test_config_mistakes_are_one_clear_error(tmp_path, text, message):
    path = tmp_path / "cell.toml"
    path.write_text(text)
    if message is None:  # found only when the map is needed
        with pytest.raises(StationError, match="register_map"):
            load_config(path).register_map()
        return
    with pytest.raises(StationError, match=message):
        load_config(path)


def test_missing_file():
    with pytest.raises(StationError, match="no such cell configuration"):
        load_config(CELLS / "nope.toml")
