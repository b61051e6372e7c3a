"""The station's import graph, function-local imports included: modules, layers, edges,
edges against the layering and cycles, at module and at package level; with --faces the
loops through package faces (`face_loops`: a module that imports `pkg`, whose
`__init__` imports that module back).

    python tools/import_graph.py [--packages] [--edges] [--faces]

A node is a module (station.identify.slm) or, with --packages, a package directly under
station/ (station.identify; a top-level module counts as its own package). An import of
a package counts as an edge to its __init__. Layers: a node's layer is one more than the
highest layer it imports (the lowest layer imports nothing of the station); nodes of a
cycle share one layer, and the edges inside a cycle are the edges against the layering.
"""

from __future__ import annotations

import argparse
import ast
import sys
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def imported_modules(path: Path, known: set[str]) -> set[str]:
    """Station modules that `path` imports anywhere in its body."""
    name = module_name(path)
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                stem = ".".join(base + ([node.module] if node.module else []))
            else:
                stem = node.module or ""
            submodules = [f"{stem}.{alias.name}" for alias in node.names]
            # `from pkg import submodule` needs the submodule only; any other name, pkg
            targets = submodules + ([stem] if not all(m in known for m in submodules) else [])
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def graph(top: str = "station", packages: bool = False) -> dict[str, set[str]]:
    files = [p for p in sorted((ROOT / top).rglob("*.py")) if not p.name.endswith("_pb2.py")]
    known = {module_name(p) for p in files}
    edges: dict[str, set[str]] = {}
    for path in files:
        src = module_name(path)
        targets = imported_modules(path, known)
        if packages:
            src = package_of(src, top)
            targets = {package_of(t, top) for t in targets}
        edges.setdefault(src, set()).update(t for t in targets if t != src)
    for targets in list(edges.values()):
        for t in targets:
            edges.setdefault(t, set())
    return edges


def _runs(tree: ast.AST) -> list[ast.AST]:
    """The nodes of a module that can run: all but the bodies of `if TYPE_CHECKING:`."""
    found, todo = [], [tree]
    while todo:
        node = todo.pop()
        found.append(node)
        if isinstance(node, ast.If) and "TYPE_CHECKING" in ast.unparse(node.test):
            todo.extend(node.orelse)
            continue
        todo.extend(ast.iter_child_nodes(node))
    return found


def face_graph(top: str = "station") -> dict[str, set[str]]:
    """The module graph as the interpreter runs it through package faces: the edges of
    `graph` outside `if TYPE_CHECKING:` blocks, and an edge to a package's `__init__`
    (its face, the node named as the package) from every import statement that names the
    package itself (`import pkg`, `from pkg import anything`), submodules included."""
    files = [p for p in sorted((ROOT / top).rglob("*.py")) if not p.name.endswith("_pb2.py")]
    known = {module_name(p) for p in files}
    faces = {module_name(p) for p in files if p.name == "__init__.py"}
    edges: dict[str, set[str]] = {}
    for path in files:
        src = module_name(path)
        package = src if path.name == "__init__.py" else src.rpartition(".")[0]
        found: set[str] = set()
        for node in _runs(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names = [alias.name for alias in node.names]
                targets = list(names)
            elif isinstance(node, ast.ImportFrom):
                stem = node.module or ""
                if node.level:
                    base = package.split(".")
                    stem = ".".join(base[: len(base) - node.level + 1] + ([stem] if stem else []))
                names = [stem]
                targets = [stem] + [f"{stem}.{alias.name}" for alias in node.names]
            else:
                continue
            for target in targets:
                while target and target not in known:
                    target = target.rpartition(".")[0]
                if target and (target not in faces or target in names):
                    found.add(target)
        edges[src] = found - {src}
    return edges


def face_loops(top: str = "station") -> list[list[str]]:
    """The cycles of `face_graph` that pass through a package face."""
    edges = face_graph(top)
    faces = {m for m in edges if (ROOT / top).joinpath(*m.split(".")[1:], "__init__.py").exists()
             or m == top}
    return [c for c in strongly_connected(edges) if len(c) > 1 and set(c) & faces]


def package_of(module: str, top: str) -> str:
    parts = module.split(".")
    return ".".join(parts[:2]) if len(parts) > 1 else top


def strongly_connected(edges: dict[str, set[str]]) -> list[list[str]]:
    """Tarjan's strongly connected components (iterative)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    components: list[list[str]] = []
    counter = 0
    for start in edges:
        if start in index:
            continue
        work = [(start, iter(sorted(edges[start])))]
        index[start] = low[start] = counter
        counter += 1
        stack.append(start)
        on_stack.add(start)
        while work:
            node, children = work[-1]
            child = next(children, None)
            if child is not None:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(edges[child]))))
                elif child in on_stack:
                    low[node] = min(low[node], index[child])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                components.append(sorted(component))
    return components


def summary(edges: dict[str, set[str]]) -> dict:
    components = strongly_connected(edges)
    component_of = {m: i for i, c in enumerate(components) for m in c}
    cycles = [c for c in components if len(c) > 1]
    layer: dict[int, int] = {}
    for i, component in enumerate(components):  # Tarjan emits sinks first
        below = [layer[component_of[t]] for m in component for t in edges[m]
                 if component_of[t] != i]
        layer[i] = 1 + max(below, default=-1)
    against = sorted((s, t) for s, ts in edges.items() for t in ts
                     if component_of[s] == component_of[t])
    return {
        "nodes": len(edges),
        "edges": sum(len(t) for t in edges.values()),
        "layers": 1 + max(layer.values(), default=-1),
        "edges_against_layering": against,
        "cycles": cycles,
        "layer_of": {m: layer[component_of[m]] for m in edges},
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--packages", action="store_true", help="one node per package")
    parser.add_argument("--edges", action="store_true", help="list the nodes by layer")
    parser.add_argument("--faces", action="store_true",
                        help="the loops through package faces (station and drivers)")
    args = parser.parse_args()
    if args.faces:
        for top in ("station", "drivers"):
            loops = face_loops(top)
            print(f"{top}: {len(loops)} loop(s) through package faces")
            for loop in loops:
                print("loop:", " ".join(loop))
        return 0
    s = summary(graph(packages=args.packages))
    print(f"{s['nodes']} nodes, {s['layers']} layers, {s['edges']} edges, "
          f"{len(s['edges_against_layering'])} against the layering, {len(s['cycles'])} cycles")
    for cycle in s["cycles"]:
        print("cycle:", " ".join(cycle))
    if args.edges:
        by_layer = defaultdict(list)
        for m, layer in s["layer_of"].items():
            by_layer[layer].append(m)
        for layer in sorted(by_layer):
            print(f"layer {layer}: {' '.join(sorted(by_layer[layer]))}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
