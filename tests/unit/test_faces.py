"""Every lazy package face (drivers/lazy_face.py) resolves each name it lists, offers its
modules as attributes, and refuses a name it does not have with AttributeError."""

from __future__ import annotations

import importlib

import pytest

from tests.conftest import ROOT

FACES = sorted(
    ".".join(init.parent.relative_to(ROOT).parts)
    for top in ("station", "drivers")
    for init in (ROOT / top).rglob("__init__.py")
    if "lazy_face(__name__" in init.read_text(encoding="utf-8")
)


def test_the_faces_are_found():
    assert {"station.run", "station.session", "station.model", "drivers.indicator"} <= set(FACES)


@pytest.mark.parametrize("name", FACES)
def test_a_face_resolves_every_name_it_lists(name: str):
    face = importlib.import_module(name)
    for exported in getattr(face, "_EXPORTS", {}):
        assert getattr(face, exported) is not None, (name, exported)
    assert set(getattr(face, "_EXPORTS", {})) <= set(dir(face))
    with pytest.raises(AttributeError):
        face.no_such_name  # noqa: B018


def test_a_face_offers_its_modules():
    from station import run as steps

    validate = importlib.import_module("station.run.validate")
    assert steps.validate.check_outputs is validate.check_outputs
    assert {"flying", "validate", "identify"} <= set(dir(steps))
    assert steps.flying.identify is importlib.import_module("station.run.flying.identify")


def test_a_module_comes_before_a_name_of_the_same_word():
    from station import run as steps

    assert steps.certify is importlib.import_module("station.run.certify")
