"""The fake controller's program side: its file system and the modules of its task.

Files (RWS 1.0 manual 3HAC050973, "File service"): `PUT /fileservice/{path}` writes a
file (201 when new, 200 when replaced), `GET` reads it (its bytes, whatever the query),
`GET` of a directory lists it (`fs-dir` and `fs-file` states, each titled by its name),
`DELETE` removes a file (204); `$HOME` and `$TEMP` always exist, and a directory exists
while it holds a file. Modules: a client loads a file into a task (RWS 1.0
`POST /rw/rapid/tasks/T_ROB1?action=loadmod` under explicit edit mastership; RWS 2.0
`POST /rw/rapid/tasks/T_ROB1/loadmod?mastership=implicit`) with the form fields
`modulepath` and `replace`. Like a controller, the fake refuses to load while RAPID runs,
a file it does not have, and a file that declares no `MODULE`. Tests read what arrived
with `files` and `modules()`.
"""

from __future__ import annotations

import re
import threading
import time

from drivers.abb.rws.fake_wire import (
    CODE_BAD_VALUE,
    CODE_BUSY,
    CODE_NOT_FOUND,
    HttpError,
    Resources,
    state,
)

MODULE_LINE = re.compile(r"^\s*MODULE\s+([A-Za-z][A-Za-z0-9_]*)", re.MULTILINE)
ROOTS = ("$HOME", "$TEMP")


class ProgramStore:
    """Files on the controller and the modules loaded in each task."""

    def __init__(self, lock: threading.RLock, task: str, module: str) -> None:
        self._lock = lock
        self.files: dict[str, bytes] = {}
        self._mtimes: dict[str, float] = {}
        self.task_modules: dict[str, list[str]] = {task: [module]}

    # --- files -------------------------------------------------------------------------
    def put(self, path: str, data: bytes) -> int:
        """Write a file; 201 (created) or 200 (replaced)."""
        path = _clean(path)
        if not path or self.is_dir(path):
            raise HttpError(400, f"{path or '/'} is a directory, not a file", CODE_BAD_VALUE)
        with self._lock:
            created = path not in self.files
            self.files[path] = bytes(data)
            self._mtimes[path] = time.time()
        return 201 if created else 200

    def get(self, path: str) -> bytes:
        with self._lock:
            data = self.files.get(_clean(path))
        if data is None:
            raise HttpError(404, f"no file {_clean(path)}", CODE_NOT_FOUND)
        return data

    def delete(self, path: str) -> None:
        with self._lock:
            if self.files.pop(_clean(path), None) is None:
                raise HttpError(404, f"no file {_clean(path)}", CODE_NOT_FOUND)

    def is_dir(self, path: str) -> bool:
        path = _clean(path)
        with self._lock:
            return path in ROOTS or any(name.startswith(path + "/") for name in self.files)

    def listing(self, path: str) -> Resources:
        """The directory's entries: `fs-dir` for a subdirectory, `fs-file` for a file."""
        path = _clean(path)
        entries: dict[str, dict[str, str]] = {}
        with self._lock:
            for name, data in sorted(self.files.items()):
                if not name.startswith(path + "/"):
                    continue
                first, _, rest = name[len(path) + 1:].partition("/")
                if rest:
                    entries.setdefault(first, state("fs-dir", first))
                else:
                    stamp = time.strftime("%Y-%m-%d T %H:%M:%S",
                                          time.gmtime(self._mtimes.get(name, 0)))
                    entries[first] = state("fs-file", first, **{
                        "fs-cdate": stamp, "fs-mdate": stamp, "fs-size": str(len(data)),
                        "fs-readonly": "false"})
        return Resources(f"/fileservice/{path}/", "fs", list(entries.values()))

    # --- modules -----------------------------------------------------------------------
    def modules(self, task: str) -> list[str]:
        with self._lock:
            return list(self.task_modules.get(task, []))

    def load(self, task: str, modulepath: str, replace: bool, running: bool) -> None:
        """Load the module file `modulepath` into `task` (the caller checked access)."""
        with self._lock:
            if running:
                raise HttpError(400, "the task is executing: stop RAPID to load a module",
                                CODE_BUSY)
            data = self.files.get(_clean(modulepath))
            if data is None:
                raise HttpError(400, f"no file {modulepath}", CODE_NOT_FOUND)
            found = MODULE_LINE.search(data.decode("utf-8", "replace"))
            if found is None:
                raise HttpError(400, f"{modulepath} declares no MODULE", CODE_BAD_VALUE)
            loaded = self.task_modules.setdefault(task, [])
            if found.group(1) in loaded and not replace:
                raise HttpError(400, f"module {found.group(1)} is already loaded",
                                CODE_BAD_VALUE)
            if found.group(1) not in loaded:
                loaded.append(found.group(1))

    def module_states(self, task: str) -> Resources:
        rows = [state("rap-module-info-li", name, name=name, type="ProgMod")
                for name in self.modules(task)]
        return Resources("/rw/rapid/", "rap", rows)


def _clean(path: str) -> str:
    return path.strip("/")
