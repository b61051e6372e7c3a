"""Counts for a closing note: imports inside functions and `Any` in annotations.

    python tools/code_counts.py [ROOT]

For station/ and drivers/ under ROOT (default: this tree): the import statements inside
a function body (excluding `if TYPE_CHECKING:` blocks, which never run), and the
annotations (arguments, returns, annotated assignments) that mention `Any`.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path


def _mentions_any(node: ast.AST | None) -> bool:
    if node is None:
        return False
    return any((isinstance(n, ast.Name) and n.id == "Any")
               or (isinstance(n, ast.Attribute) and n.attr == "Any")
               or (isinstance(n, ast.Constant) and isinstance(n.value, str)
                   and "Any" in n.value.replace("Anything", ""))
               for n in ast.walk(node))


def _own_body(function: ast.AST) -> list[ast.AST]:
    """The nodes of a function's body outside the functions defined in it."""
    found, todo = [], list(ast.iter_child_nodes(function))
    while todo:
        node = todo.pop()
        found.append(node)
        if not isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda):
            todo.extend(ast.iter_child_nodes(node))
    return found


def counts(path: Path) -> tuple[int, int]:
    """(imports inside functions, annotations mentioning Any) of one module."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    in_function = sum(isinstance(node, ast.Import | ast.ImportFrom)
                      for function in ast.walk(tree)
                      if isinstance(function, ast.FunctionDef | ast.AsyncFunctionDef)
                      for node in _own_body(function))
    annotations = 0
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef | ast.AsyncFunctionDef):
            args = [*node.args.posonlyargs, *node.args.args, *node.args.kwonlyargs,
                    *(a for a in (node.args.vararg, node.args.kwarg) if a is not None)]
            annotations += sum(_mentions_any(a.annotation) for a in args)
            annotations += _mentions_any(node.returns)
        elif isinstance(node, ast.AnnAssign):
            annotations += _mentions_any(node.annotation)
    return in_function, annotations


def main() -> int:
    root = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).resolve().parents[1]
    for top in ("station", "drivers"):
        totals = [0, 0]
        for path in sorted((root / top).rglob("*.py")):
            for k, value in enumerate(counts(path)):
                totals[k] += value
        print(f"{top}: {totals[0]} imports inside functions, {totals[1]} annotations with Any")
    return 0


if __name__ == "__main__":
    sys.exit(main())
