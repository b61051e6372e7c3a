"""The fake controller's program side: its file system and the modules of its task.

A client uploads a file (`PUT /fileservice/$HOME/NAME.mod`) and loads it as a module
into a task (RWS 1.0: `POST /rw/rapid/tasks/T_ROB1?action=loadmod` under edit mastership;
RWS 2.0: `POST /rw/rapid/tasks/T_ROB1/loadmod?mastership=implicit`), with the form fields
`modulepath` and `replace`; `GET` of the task's modules lists them. Like a controller,
the fake refuses (`ProgramRefused`) to load while RAPID runs, a file it does not have,
and a file that does not declare a `MODULE`. Tests read what arrived with `files` and
`modules`.
"""

from __future__ import annotations

import re
from typing import Any

MODULE_LINE = re.compile(r"^\s*MODULE\s+([A-Za-z][A-Za-z0-9_]*)", re.MULTILINE)


class ProgramRefused(Exception):
    """A program request the controller refuses: HTTP status, message and the kind of
    refusal ("busy", "not_found", "bad_value", "no_mastership"; the fake's return code)."""

    def __init__(self, status: int, message: str, kind: str) -> None:
        super().__init__(message)
        self.status, self.message, self.kind = status, message, kind


class ProgramStore:
    """Mixed into `FakeController`: `route_program` answers the program requests (None
    for any other request). Uses the controller's lock, RAPID state and mastership."""

    def init_program(self, task: str, module: str) -> None:
        self.files: dict[str, bytes] = {}
        self.task_modules: dict[str, list[str]] = {task: [module]}

    def modules(self, task: str) -> list[str]:
        with self._lock:
            return list(self.task_modules.get(task, []))

    def route_program(self, method: str, path: str, params: dict[str, str],
                      form: dict[str, str], body: bytes, session: str) -> tuple[int, Any] | None:
        rw6 = self.dialect == "rw6"
        if path.startswith("/fileservice/"):
            if method != "PUT":
                return None
            name = path[len("/fileservice/"):]
            with self._lock:
                created = name not in self.files
                self.files[name] = body
            return (201 if created else 200), None
        task = self._loadmod_task(method, path, params)
        if task is not None:
            self._need_program_mastership(params, session)
            modulepath = form.get("modulepath", "")
            with self._lock:
                if self._running:
                    raise ProgramRefused(400, "the task is executing: stop RAPID to load a "
                                         "module", "busy")
                data = self.files.get(modulepath)
                if data is None:
                    raise ProgramRefused(400, f"no file {modulepath}", "not_found")
                found = MODULE_LINE.search(data.decode("utf-8", "replace"))
                if found is None:
                    raise ProgramRefused(400, f"{modulepath} declares no MODULE", "bad_value")
                loaded = self.task_modules.setdefault(task, [])
                if found.group(1) in loaded and form.get("replace") != "true":
                    raise ProgramRefused(400, f"module {found.group(1)} is already loaded",
                                         "bad_value")
                if found.group(1) not in loaded:
                    loaded.append(found.group(1))
            return 204, None
        listed = self._modules_task(method, path, params, rw6)
        if listed is not None:
            rows = [{"_type": "rap-module-info-li", "_title": name, "name": name,
                     "type": "ProgMod"} for name in self.modules(listed)]
            links = {"base": {"href": f"{self.url}/rw/rapid/"}}
            if rw6:
                return 200, {"_links": links, "_embedded": {"_type": "rap", "_state": rows}}
            return 200, {"_links": links, "state": rows}
        return None

    def _loadmod_task(self, method: str, path: str, params: dict[str, str]) -> str | None:
        if method != "POST" or not path.startswith("/rw/rapid/tasks/"):
            return None
        rest = path[len("/rw/rapid/tasks/"):].split("/")
        if self.dialect == "rw6":
            return rest[0] if len(rest) == 1 and params.get("action") == "loadmod" else None
        return rest[0] if len(rest) == 2 and rest[1] == "loadmod" else None

    def _modules_task(self, method: str, path: str, params: dict[str, str],
                      rw6: bool) -> str | None:
        if method != "GET":
            return None
        if rw6:
            return params.get("task") if path == "/rw/rapid/modules" else None
        rest = path[len("/rw/rapid/tasks/"):].split("/") if path.startswith(
            "/rw/rapid/tasks/") else []
        return rest[0] if len(rest) == 2 and rest[1] == "modules" else None

    def _need_program_mastership(self, params: dict[str, str], session: str) -> None:
        with self._lock:
            if self.dialect == "rw6":  # RWS 1.0: explicit edit mastership
                ok = self._master == session
            else:
                ok = (params.get("mastership") == "implicit" and self._master in (None, session)
                      ) or self._master == session
        if not ok:
            raise ProgramRefused(403, "loading a module needs edit mastership",
                                 "no_mastership")
