"""The cell configuration's [identity] section: parsed, checked, merged into the session's
nested identity (station.session's schema)."""

from __future__ import annotations

import pytest

from drivers.indicator import GENERIC_FLOAT32
from station.config.cell import IdentityConfig, config_from_json, load_config
from station.errors import StationError
from station.run.devices import DEFAULT_SENSOR_MODEL, cell_identity
from station.session import schema
from tests.conftest import FIXTURES

CELLS = FIXTURES / "cells"


def test_identity_section_is_parsed(tmp_path):
    path = tmp_path / "cell.toml"
    path.write_text('[identity]\nrobot_serial = "120-512345"\nsensor_serial = "DS-42"\n'
                    'operator = "J. Doe"\n', encoding="utf-8")
    config = load_config(path)
    assert config.identity == IdentityConfig(robot_serial="120-512345", sensor_serial="DS-42",
                                             operator="J. Doe")
    assert config_from_json(config.to_json()).identity == config.identity


def test_identity_section_is_optional(tmp_path):
    path = tmp_path / "cell.toml"
    path.write_text('[cell]\nname = "bare"\n', encoding="utf-8")
    assert load_config(path).identity == IdentityConfig()
    # a session stored before [identity] existed still rebuilds its configuration
    doc = load_config(path).to_json()
    del doc["identity"]
    assert config_from_json(doc).identity == IdentityConfig()


@pytest.mark.parametrize("text, message", [
    ('[identity]\nrobot_seral = "1"\n', r"\[identity\] unknown key\(s\) robot_seral"),
    ("[identity]\nrobot_serial = 120500000\n", r"\[identity\] robot_serial: expected a string"),
    ('identity = "x"\n', r"\[identity\] must be a table"),
])
def test_identity_mistakes_are_one_clear_error(tmp_path, text, message):
    path = tmp_path / "cell.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(StationError, match=message):
        load_config(path)


def test_real_cell_example_names_its_instruments():
    ident = load_config(CELLS / "irb120-cell.toml").identity
    assert ident.robot_serial == "120-500000"
    assert ident.sensor_serial and ident.indicator_serial and ident.controller


def test_cell_identity_fills_the_session_schema_from_the_config():
    config = load_config(CELLS / "irb120-cell.toml")
    ident = cell_identity(config, GENERIC_FLOAT32, controller_url="http://192.168.125.1",
                          robotware=6)
    assert set(ident) == set(schema.IDENTITY_FIELDS) | {"operator"}
    for group, fields in schema.IDENTITY_FIELDS.items():
        assert set(ident[group]) == set(fields)
    assert ident["robot"] == {"model": "irb120", "serial": "120-500000",
                              "controller": "IRC5 Compact 120-500000", "robotware": "6"}
    assert ident["sensor"]["serial"] == "DS-000000"
    assert ident["indicator"]["model"] == "Lumel N31U"
    assert ident["indicator"]["register_map"]["name"] == GENERIC_FLOAT32.name


def test_cell_identity_defaults_without_the_section(tmp_path):
    path = tmp_path / "cell.toml"
    path.write_text("", encoding="utf-8")
    ident = cell_identity(load_config(path), GENERIC_FLOAT32, controller_url="http://x",
                          robotware=None)
    assert ident["robot"]["controller"] == "http://x"
    assert ident["robot"]["robotware"] == "" and ident["robot"]["serial"] == ""
    assert ident["sensor"]["model"] == DEFAULT_SENSOR_MODEL
    assert ident["indicator"]["model"] == GENERIC_FLOAT32.name
    assert ident["operator"] == ""
