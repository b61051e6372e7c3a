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
