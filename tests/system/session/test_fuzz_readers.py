"""Property-based fuzzing of every reader of a file a person gives the station (hypothesis).

For each file kind (pose CSV, session, calibration JSON, plan CSV, cell TOML, register
map) random and mutated inputs must give either a valid result or a `StationError` of
one line: never another exception, never a hang (a per-example deadline), and never a
change to the file read (a session file above all). Mutations start from a valid file
and edit, delete or replace one to three of its values with hostile ones (NaN, inf,
huge, wrongly typed, empty); a fifth of the inputs are raw random bytes.

Runs derandomized (the same examples every run, so CI is reproducible), EXAMPLES = 200
per reader; `STATION_FUZZ_EXAMPLES=5000` fuzzes deeper, with fresh random examples.

Deep runs of `test_session` found byte flips after which HDF5 itself never returned from
reading the root attributes (a global heap free-space object of size 0: the library's parser
advances by nothing, in C with the GIL held, so no deadline can stop it). The reader now
refuses such a file first (station/session/global_heap.py); run deep fuzzing with
`-o faulthandler_timeout=30` to see the stack of any other hang.
"""

from __future__ import annotations

import contextlib
import copy
import hashlib
import json
import math
import os
import shutil
import tomllib
from datetime import timedelta
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st

from drivers.indicator import GENERIC_FLOAT32
from station.errors import StationError
from station.inputs.poses import JOINT_LIMIT_MARGIN_DEG
from station.robots import load_robot
from tests.cli import ROOT
from tests.system.session.session_kill_writer import CONFIG, IDENTITY, make_plan, make_record

pytestmark = [pytest.mark.system, pytest.mark.timeout(120)]

EXAMPLES = int(os.environ.get("STATION_FUZZ_EXAMPLES", "200"))
FUZZ = settings(
    max_examples=EXAMPLES,
    deadline=timedelta(seconds=3),  # a reader that hangs fails its example
    derandomize="STATION_FUZZ_EXAMPLES" not in os.environ,  # deep runs explore afresh
    database=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture,
                           HealthCheck.data_too_large],
)
ROBOT = load_robot("irb120")

# -- hostile values ---------------------------------------------------------------------------

JUNK_TEXT = st.sampled_from(["", " ", "nan", "NaN", "inf", "-inf", "1e999", "-1e999", "x",
                             "0x1F", "1,5", "--1", "1e", "\x00", "é", "720", "-720", "1e308",
                             "None", "true", '"', "9E+09"])
NUMBER_TEXT = st.one_of(
    st.floats(-1000, 1500, allow_nan=False).map(lambda v: f"{v:.4f}"),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**6, 10**6).map(str),
    JUNK_TEXT,
)
JSON_JUNK = st.one_of(
    st.none(), st.booleans(), st.integers(-10**20, 10**20),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=6),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=40),
    st.lists(st.integers(), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(),
                                                          max_size=2),
)
TOML_JUNK = st.one_of(
    st.booleans(), st.integers(-2**63, 2**63 - 1),
    st.floats(allow_nan=True, allow_infinity=True), st.text(max_size=8),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=5),
    st.lists(st.integers(-10, 10), max_size=5), st.lists(st.text(max_size=3), max_size=3),
    st.just({}), st.dictionaries(st.sampled_from(["a", "port", "x"]), st.integers(), max_size=2),
)


def _paths(doc: Any, prefix: tuple = (), depth: int = 3) -> list[tuple]:
    """Every key path of `doc` down to `depth` (lists: first and last item)."""
    out = [prefix] if prefix else []
    if depth == 0:
        return out
    if isinstance(doc, dict):
        for key, value in doc.items():
            out += _paths(value, (*prefix, key), depth - 1)
    elif isinstance(doc, list) and doc:
        for index in sorted({0, len(doc) - 1}):
            out += _paths(doc[index], (*prefix, index), depth - 1)
    return out


def _edit(doc: Any, path: tuple, action: str, value: Any) -> None:
    parent = doc
    for key in path[:-1]:
        parent = parent[key]
    key = path[-1]
    if action == "delete":
        del parent[key]
    elif action == "truncate" and isinstance(parent[key], list | str):
        parent[key] = parent[key][: len(parent[key]) // 2]
    else:
        parent[key] = value


def mutated(base: Any, junk: st.SearchStrategy) -> st.SearchStrategy:
    """Copies of `base` with one to three values deleted, truncated or replaced by junk."""
    paths = _paths(base)
    edit = st.tuples(st.sampled_from(paths), st.sampled_from(["set", "set", "delete", "truncate"]),
                     junk)

    def apply(edits: list) -> Any:
        doc = copy.deepcopy(base)
        for path, action, value in edits:
            # an earlier edit may have removed or replaced this path
            with contextlib.suppress(KeyError, IndexError, TypeError):
                _edit(doc, path, action, value)
        return doc

    return st.lists(edit, min_size=1, max_size=3).map(apply)


def _toml_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float) and math.isnan(value):
        return "nan"
    if isinstance(value, float) and math.isinf(value):
        return "inf" if value > 0 else "-inf"
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, int):
        return str(value)
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, list):
        return "[" + ", ".join(_toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        items = (f"{json.dumps(k)} = {_toml_value(v)}" for k, v in value.items())
        return "{" + ", ".join(items) + "}"
    raise TypeError(type(value))


def to_toml(doc: dict[str, Any]) -> str:
    """A minimal TOML writer: top-level tables of scalars, lists and inline tables."""
    lines = []
    for name, table in doc.items():
        if not isinstance(table, dict):
            lines.append(f"{json.dumps(name)} = {_toml_value(table)}")
            continue
        lines.append(f"[{json.dumps(name)}]")
        lines += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def as_file_bytes(text_or_doc: st.SearchStrategy) -> st.SearchStrategy:
    """Mostly the given inputs, a fifth raw random bytes."""
    return st.one_of(text_or_doc, text_or_doc, text_or_doc, text_or_doc, st.binary(max_size=3000))


def check_one_line(exc: StationError) -> None:
    event("refused")
    message = str(exc)
    assert message.strip() and "\n" not in message, repr(message)


class Scratch:
    """One file rewritten for every example; its digest is checked after each read."""

    def __init__(self, folder: Path, name: str) -> None:
        self.path = folder / name

    def write(self, content: str | bytes) -> str:
        data = content.encode("utf-8", "surrogatepass") if isinstance(content, str) else content
        self.path.write_bytes(data)
        return hashlib.sha256(data).hexdigest()

    def unchanged(self, digest: str) -> None:
        assert hashlib.sha256(self.path.read_bytes()).hexdigest() == digest, "reader changed it"


# -- pose CSV ------------------------------------------------------------------------------------

POSE_COLUMNS = ["x", "y", "z", "q1", "q2", "q3", "q4", "q5", "q6", "L"]
JOINT = st.floats(-60, 60, allow_nan=False).map(lambda v: f"{v:.3f}")
PLAUSIBLE = {"L": st.floats(100, 1000).map(lambda v: f"{v:.4f}"),
             "index": st.integers(0, 200).map(str)}


@st.composite
def csv_text(draw: st.DrawFn, headers: list[list[str]]) -> str:
    """A valid CSV of one of `headers`, then (mostly) one to three corruptions of it."""
    columns = list(draw(st.sampled_from(headers)))
    if draw(st.booleans()):
        columns = draw(st.permutations(columns))
    rows = [[draw(PLAUSIBLE.get(c, JOINT)) for c in columns]
            for _ in range(draw(st.integers(1, 12)))]
    sep, newline = ",", draw(st.sampled_from(["\n", "\r\n"]))
    if draw(st.integers(0, 9)) < 7:
        for _ in range(draw(st.integers(1, 3))):
            kind = draw(st.sampled_from(["cell", "cell", "cell", "short", "long", "header",
                                         "no-header", "sep", "empty-lines", "no-rows"]))
            row = draw(st.integers(0, len(rows) - 1)) if rows else 0
            if kind == "cell" and rows and rows[row]:
                rows[row][draw(st.integers(0, len(rows[row]) - 1))] = draw(NUMBER_TEXT)
            elif kind == "short" and rows and rows[row]:
                rows[row].pop()
            elif kind == "long" and rows:
                rows[row].append(draw(NUMBER_TEXT))
            elif kind == "header" and columns:
                columns[draw(st.integers(0, len(columns) - 1))] = draw(
                    st.sampled_from(["q7", "", " L ", "Q1", "x", "q1", "index"]))
            elif kind == "no-header":
                columns = rows.pop(0) if rows else []
            elif kind == "sep":
                sep = draw(st.sampled_from([";", "\t", ", "]))
            elif kind == "empty-lines":
                rows.insert(row, [])
            else:
                rows = []
    return newline.join(sep.join(r) for r in [columns, *rows]) + newline


@FUZZ
@given(content=as_file_bytes(csv_text([POSE_COLUMNS, POSE_COLUMNS[3:]])))
def test_pose_csv(tmp_path_factory: pytest.TempPathFactory, content: str | bytes) -> None:
    from station.model.data import read_csv

    scratch = Scratch(tmp_path_factory.getbasetemp(), "poses.csv")
    digest = scratch.write(content)
    try:
        data = read_csv(scratch.path)
    except StationError as exc:
        check_one_line(exc)
    else:
        event("accepted")
        n = data.n_poses
        assert n >= 1 and data.joints_deg.shape == (n, 6) and np.all(data.length_mm > 0)
        assert np.all(np.isfinite(data.joints_deg))
        assert np.all(data.joints_deg <= ROBOT.joint_max_deg + JOINT_LIMIT_MARGIN_DEG)
        assert np.all(data.joints_deg >= ROBOT.joint_min_deg - JOINT_LIMIT_MARGIN_DEG)
    scratch.unchanged(digest)


# -- plan CSV ------------------------------------------------------------------------------------

PLAN_COLUMNS = ["index", "q1", "q2", "q3", "q4", "q5", "q6"]


@FUZZ
@given(content=as_file_bytes(csv_text([PLAN_COLUMNS, PLAN_COLUMNS[1:]])))
def test_plan_csv(tmp_path_factory: pytest.TempPathFactory, content: str | bytes) -> None:
    from station.plan.design import read_plan

    scratch = Scratch(tmp_path_factory.getbasetemp(), "plan.csv")
    digest = scratch.write(content)
    try:
        joints = read_plan(scratch.path)
    except StationError as exc:
        check_one_line(exc)
    else:
        event("accepted")
        assert joints.ndim == 2 and joints.shape[1] == 6 and np.all(np.isfinite(joints))
        assert np.all((joints >= ROBOT.joint_min_deg) & (joints <= ROBOT.joint_max_deg))
    scratch.unchanged(digest)


# -- calibration JSON ----------------------------------------------------------------------------

@pytest.fixture(scope="module")
def calibration_doc(robotcali_csv: Path) -> dict[str, Any]:
    from station.identify.calibrate import Settings, calibrate
    from station.session.pose_files import load_poses

    data = load_poses(robotcali_csv)
    calibration = calibrate(data.subset(np.arange(40)), Settings(method="lm", cv_folds=0))
    return json.loads(json.dumps(calibration.to_json()))


@FUZZ
@given(data=st.data())
def test_calibration_json(tmp_path_factory: pytest.TempPathFactory, calibration_doc: dict,
                          data: st.DataObject) -> None:
    from station.model.calibration import read_calibration

    doc = data.draw(mutated(calibration_doc, JSON_JUNK).map(json.dumps) | st.binary(max_size=2000))
    scratch = Scratch(tmp_path_factory.getbasetemp(), "cal.json")
    digest = scratch.write(doc)
    try:
        calibration = read_calibration(scratch.path)
    except StationError as exc:
        check_one_line(exc)
    else:
        event("accepted")
        assert calibration.values.shape == (31,) and np.all(np.isfinite(calibration.values))
        assert np.all(np.isfinite(calibration.base_values))
    scratch.unchanged(digest)


# -- cell TOML -----------------------------------------------------------------------------------

SIM_TOML = ROOT / "fixtures" / "cells" / "sim.toml"
CELL_DOCS = [tomllib.loads(SIM_TOML.read_text()),
             tomllib.loads((ROOT / "fixtures" / "cells" / "irb120-cell.toml").read_text())]


@FUZZ
@given(content=as_file_bytes(st.sampled_from(CELL_DOCS).flatmap(
    lambda doc: mutated(doc, TOML_JUNK)).map(to_toml)))
def test_cell_toml(tmp_path_factory: pytest.TempPathFactory, content: str | bytes) -> None:
    from station.config.cell import load_config

    folder = tmp_path_factory.getbasetemp() / "cells"
    folder.mkdir(exist_ok=True)
    maps = folder.parent / "indicators"  # irb120-cell.toml names ../indicators/lumel-n31u.toml
    if not maps.exists():
        shutil.copytree(ROOT / "fixtures" / "indicators", maps)
    scratch = Scratch(folder, "cell.toml")
    digest = scratch.write(content)
    try:
        config = load_config(scratch.path)
        config.register_map()
    except StationError as exc:
        check_one_line(exc)
    else:
        event("accepted")
        low, high = config.geometry.cable_range_mm
        assert 0 < low < high and all(map(math.isfinite, config.geometry.anchor_mm))
    scratch.unchanged(digest)


# -- register map --------------------------------------------------------------------------------

MAP_DOCS = [tomllib.loads(p.read_text()) for p in sorted((ROOT / "fixtures" / "indicators")
                                                        .glob("*.toml"))]


@FUZZ
@given(content=as_file_bytes(st.sampled_from(MAP_DOCS).flatmap(
    lambda doc: mutated(doc, TOML_JUNK)).map(to_toml)))
def test_register_map(tmp_path_factory: pytest.TempPathFactory, content: str | bytes) -> None:
    from station.inputs.register_map import resolve_register_map

    scratch = Scratch(tmp_path_factory.getbasetemp(), "map.toml")
    digest = scratch.write(content)
    try:
        register_map = resolve_register_map(str(scratch.path), "--map")
    except StationError as exc:
        check_one_line(exc)
    else:
        event("accepted")
        assert type(register_map) is type(GENERIC_FLOAT32)
        assert math.isfinite(register_map.scale) and register_map.scale != 0
    scratch.unchanged(digest)


# -- session -------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def session_bytes(tmp_path_factory: pytest.TempPathFactory) -> bytes:
    from station.session import SessionWriter

    path = tmp_path_factory.mktemp("session") / "s.h5"
    with SessionWriter.create(path, IDENTITY, CONFIG, make_plan(6)) as writer:
        for i in range(6):
            writer.append_pose(make_record(i))
        writer.close(complete=True)
    return path.read_bytes()


@st.composite
def session_mutation(draw: st.DrawFn, size: int) -> list[tuple[str, int, int]]:
    edits = []
    for _ in range(draw(st.integers(1, 4))):
        kind = draw(st.sampled_from(["flip", "flip", "flip", "zero", "truncate", "garbage"]))
        offset = draw(st.one_of(st.integers(0, 4096), st.integers(0, size - 1)))  # headers, heap
        edits.append((kind, offset, draw(st.integers(0, 255))))
    return edits


def _mutate_session(data: bytes, edits: list[tuple[str, int, int]]) -> bytes:
    buf = bytearray(data)
    for kind, offset, value in edits:
        offset = min(offset, max(len(buf) - 1, 0))
        if not buf:
            break
        if kind == "flip":
            buf[offset] ^= value or 1
        elif kind == "zero":
            buf[offset:offset + 64] = bytes(len(buf[offset:offset + 64]))
        elif kind == "truncate":
            del buf[offset:]
        else:
            buf[offset:offset + 8] = bytes([value]) * 8
    return bytes(buf)


@FUZZ
@given(data=st.data())
def test_session(tmp_path_factory: pytest.TempPathFactory, session_bytes: bytes,
                 data: st.DataObject) -> None:
    from station.session import read_poses, read_session

    edits = data.draw(session_mutation(len(session_bytes)))
    scratch = Scratch(tmp_path_factory.getbasetemp(), "fuzzed.h5")
    digest = scratch.write(_mutate_session(session_bytes, edits))
    try:
        session = read_session(scratch.path)
        poses = read_poses(scratch.path) if session.n_poses else None
    except StationError as exc:
        check_one_line(exc)
    else:
        event("accepted")
        assert 0 <= session.n_poses <= 6
        if poses is not None:
            assert np.all(np.isfinite(poses.joints_deg)) and np.all(poses.length_mm > 0)
    scratch.unchanged(digest)


def test_the_recordings_are_untouched_by_reading() -> None:
    from station.session import read_session

    for path in sorted((ROOT / "recordings").glob("*.h5")):
        before = hashlib.sha256(path.read_bytes()).hexdigest()
        read_session(path)
        assert hashlib.sha256(path.read_bytes()).hexdigest() == before, path
