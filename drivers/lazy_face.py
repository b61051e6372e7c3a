"""A package face that resolves its names on first use (PEP 562), for station/ and drivers/.

A face built this way imports none of its package's modules: `import pkg` costs nothing,
a name's module (and what that module needs: numpy, h5py, pymodbus) loads when the name is
first read, and a module of the package may import a sibling through the face without a
loop. The names are listed once, each with its module:

    _EXPORTS = {"read_poses": "reader", "SessionWriter": "writer"}
    __getattr__, __dir__ = lazy_face(__name__, _EXPORTS)

with the same names imported under `if TYPE_CHECKING:` for type checkers. A face may
offer its modules instead (`lazy_face(__name__)`): `from station import model` at a
module's top, `model.report.metrics_table(...)` where it is used. It lives in
drivers/, the lower of the two roots, so that both use the one copy (textual's
`widgets/__init__.py` is the pattern).
"""

from __future__ import annotations

import importlib
import pkgutil
import sys
from collections.abc import Callable, Iterable, Mapping


def lazy_face(package: str, exports: Mapping[str, str] | None = None,
              modules: Iterable[str] | None = None
              ) -> tuple[Callable[[str], object], Callable[[], list[str]]]:
    """`__getattr__` and `__dir__` for `package` whose names `exports` maps to modules
    (relative to the package), and whose submodules are reached as attributes
    (`steps.validate.check_outputs`): `modules`, or when None every module the package's
    folder holds. A name, once resolved, is cached in the package."""
    exports = exports or {}
    listed = None if modules is None else frozenset(modules)

    def submodules() -> frozenset[str]:
        """The package's modules: as given, or its folder's, read when first asked (a
        face's import stays free of file-system scans)."""
        nonlocal listed
        if listed is None:
            path = sys.modules[package].__path__
            listed = frozenset(m.name for m in pkgutil.iter_modules(path))
        return listed

    def __getattr__(name: str) -> object:
        if name in submodules():  # a module before a name of the same word (run.certify)
            return importlib.import_module(f"{package}.{name}")
        module = exports.get(name)
        if module is None:
            raise AttributeError(f"module {package!r} has no attribute {name!r}")
        value = getattr(importlib.import_module(f"{package}.{module}"), name)
        setattr(sys.modules[package], name, value)
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(sys.modules[package])) | set(exports) | submodules())

    return __getattr__, __dir__
