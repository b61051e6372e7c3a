"""The fake controller's reply bodies and file store, without a socket: RWS 1.0 XHTML (the
default, 3HAC050973 "Common URL parameters") and JSON, RWS 2.0 hal+json, error bodies,
and the file service's directory listing."""

from __future__ import annotations

import json
import threading
import xml.etree.ElementTree as ET

import pytest

from drivers.abb.rws.fake_program import ProgramStore
from drivers.abb.rws.fake_wire import HttpError, Resources, render, render_error, state

NS = "{http://www.w3.org/1999/xhtml}"
BODY = Resources("/rw/panel/", "pnl", [state("pnl-opmode", "opmode", opmode="MANR")])


def test_rw6_xhtml_carries_the_same_fields_as_json() -> None:
    ctype, page = render("rw6", "http://h", BODY, xhtml=True)
    assert ctype == "application/xhtml+xml"
    root = ET.fromstring(page)
    assert root.find(f"{NS}head/{NS}base").get("href") == "http://h/rw/panel/"
    item = root.find(f".//{NS}li")
    assert (item.get("class"), item.get("title")) == ("pnl-opmode", "opmode")
    assert item.find(f"{NS}span[@class='opmode']").text == "MANR"
    ctype, doc = render("rw6", "http://h", BODY, xhtml=False)
    assert ctype == "application/json"
    assert json.loads(doc)["_embedded"]["_state"][0]["opmode"] == "MANR"


def test_rw7_is_hal_json_whatever_xhtml_says() -> None:
    ctype, doc = render("rw7", "https://h", BODY, xhtml=True)
    assert ctype == "application/hal+json;v=2.0"
    assert json.loads(doc)["state"][0]["opmode"] == "MANR"


@pytest.mark.parametrize("xhtml", [True, False])
def test_rw6_errors_carry_code_and_message(xhtml: bool) -> None:
    err = HttpError(403, "mastership is held by <another> client", -1073445876)
    ctype, body = render_error("rw6", err, xhtml=xhtml)
    if xhtml:
        root = ET.fromstring(body)
        spans = {s.get("class"): s.text for s in root.iter(f"{NS}span")}
        assert spans == {"code": "-1073445876", "msg": "mastership is held by <another> client"}
    else:
        status = json.loads(body)["_embedded"]["status"]
        assert status == {"code": -1073445876, "msg": "mastership is held by <another> client"}


def test_file_store_lists_files_and_subdirectories() -> None:
    store = ProgramStore(threading.RLock(), "T_ROB1", "StationMove")
    assert store.is_dir("$HOME") and store.listing("$HOME").states == []
    assert store.put("$HOME/a.mod", b"x") == 201 and store.put("$HOME/a.mod", b"xy") == 200
    store.put("$HOME/sub/b.mod", b"y")
    listed = {(s["_type"], s["_title"]) for s in store.listing("$HOME/").states}
    assert listed == {("fs-file", "a.mod"), ("fs-dir", "sub")}
    assert store.get("/$HOME/a.mod") == b"xy"
    with pytest.raises(HttpError) as info:
        store.put("$HOME/sub", b"z")
    assert info.value.status == 400
    store.delete("$HOME/a.mod")
    with pytest.raises(HttpError) as info:
        store.get("$HOME/a.mod")
    assert info.value.status == 404
