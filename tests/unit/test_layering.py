"""The station's import graph has no cycles and no edge against its layering, counting
function-local imports, at module and at package level (tools/import_graph.py); the
drivers never import the station, and runtime code never imports tests."""

from __future__ import annotations

import ast
import sys

from tests.conftest import ROOT

sys.path.insert(0, str(ROOT / "tools"))
import import_graph  # noqa: E402


def test_no_cycles_between_modules():
    summary = import_graph.summary(import_graph.graph())
    assert summary["cycles"] == []
    assert summary["edges_against_layering"] == []


def test_no_cycles_between_packages():
    summary = import_graph.summary(import_graph.graph(packages=True))
    assert summary["cycles"] == []


def test_no_loops_through_package_faces():
    """A module that imports its package's face (`from pkg import x`) while the face
    imports that module back is a loop the module graph does not show; the station has
    none. The drivers' loops are counted: the two in drivers/abb (owned elsewhere) are
    the known ones, and no new one may join them."""
    assert import_graph.face_loops("station") == []
    known = [["drivers.abb.egm", "drivers.abb.egm.codec", "drivers.abb.egm.listener",
              "drivers.abb.egm.streamer"], ["drivers.abb.rws", "drivers.abb.rws.mover"]]
    loops = import_graph.face_loops("drivers")
    assert len(loops) <= 2 and all(loop in known for loop in loops)


def test_a_planted_face_loop_is_found(tmp_path, monkeypatch):
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("from pkg.a import f\n")
    (package / "a.py").write_text("from pkg import b\n\ndef f():\n    pass\n")
    (package / "b.py").write_text("import typing\n")
    monkeypatch.setattr(import_graph, "ROOT", tmp_path)
    assert import_graph.face_loops("pkg") == [["pkg", "pkg.a"]]


def test_front_ends_sit_on_top():
    """Nothing below the front ends imports them: commands/ and tui/ only ask and show."""
    edges = import_graph.graph(packages=True)
    front = {"station.commands", "station.tui", "station.cli"}
    below = {src for src, targets in edges.items() if targets & front} - front
    assert below == set()


def test_a_planted_cycle_is_found():
    edges = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    summary = import_graph.summary(edges)
    assert summary["cycles"] == [["a", "b", "c"]]
    assert len(summary["edges_against_layering"]) == 3
    assert summary["layer_of"]["d"] == summary["layer_of"]["a"] + 1


def _imported_roots(top: str) -> set[str]:
    roots = set()
    for path in (ROOT / top).rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                roots |= {alias.name.split(".")[0] for alias in node.names}
            elif isinstance(node, ast.ImportFrom) and node.module and not node.level:
                roots.add(node.module.split(".")[0])
    return roots


def test_drivers_never_import_the_station_and_nothing_imports_tests():
    assert "station" not in _imported_roots("drivers")
    assert "tests" not in _imported_roots("drivers") | _imported_roots("station")
