"""The fake controller's two dialects: where each resource lives and how an action is named.

RWS 1.0 (RobotWare 6) names an action in the query (`?action=set`) and serves XHTML
unless the query has `json=1`; RWS 2.0 (RobotWare 7) names it in the path
(`/execution/start`), wants `Accept: application/hal+json;v=2.0` and form bodies typed
`application/x-www-form-urlencoded;v=2.0` (406 and 415 otherwise), and takes
`mastership=implicit` on a write. Paths per the RWS 1.0 manual 3HAC050973 and the RWS 2.0
API reference.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.abb.rws.fake_routes import Handler, Reply, Routes
from drivers.abb.rws.fake_wire import (
    CODE_NO_MASTERSHIP,
    CODE_NOT_FOUND,
    FakeRequest,
    HttpError,
)

if TYPE_CHECKING:
    from drivers.abb.rws.fake import FakeController


class Rws1Routes(Routes):
    """RWS 1.0, RobotWare 6."""

    dialect = "rw6"
    ctrlstate_path = "/rw/panel/ctrlstate"
    rwversion = "6.15.00.0000"

    def exact(self) -> dict[tuple[str, str], Handler]:
        return {**super().exact(), ("GET", "/rw/rapid/modules"): self._modules_query}

    def _modules_query(self, req: FakeRequest) -> Reply:
        task = req.params.get("task", self.ctl.rapid.task)
        if task != self.ctl.rapid.task:
            raise HttpError(400, f"no RAPID task {task}", CODE_NOT_FOUND)
        return self.modules(task)

    def symbol_key(self, path: str) -> tuple[str, str, str] | None:
        prefix = "/rw/rapid/symbol/data/RAPID/"
        parts = path[len(prefix):].split("/") if path.startswith(prefix) else []
        return (parts[0], parts[1], parts[2]) if len(parts) == 3 else None

    def is_set(self, req: FakeRequest) -> bool:
        return req.params.get("action") == "set"

    def execution_action(self, req: FakeRequest) -> str | None:
        if req.method == "POST" and req.path == "/rw/rapid/execution":
            action = req.params.get("action")
            return action if action in ("start", "stop") else None
        return None

    def mastership_action(self, req: FakeRequest) -> str | None:
        # "/rw/mastership" (all domains) and "/rw/mastership/{domain}" (3HAC050973,
        # "Mastership request", "Operations on Mastership domains")
        if req.method == "POST" and req.path.startswith("/rw/mastership"):
            action = req.params.get("action")
            return action if action in ("request", "release") else None
        return None

    def task_request(self, req: FakeRequest) -> tuple[str, str] | None:
        prefix = "/rw/rapid/tasks/"
        if not req.path.startswith(prefix) or "/" in req.path[len(prefix):]:
            return None
        task = req.path[len(prefix):]
        if req.method == "GET":
            return task, "state"
        action = req.params.get("action", "")
        return (task, action) if req.method == "POST" and action else None

    def need_write(self, req: FakeRequest) -> None:
        # RAPID data and execution: mastership is taken for the call when it is free
        # (3HAC050973 "Update RAPID variable current value"), RMMP first in manual mode.
        self.ctl.access.need_write(req.session, self.ctl.rapid.opmode)

    def need_load(self, req: FakeRequest) -> None:
        # Loading a module changes the program: RWS 1.0 wants edit mastership requested
        # (3HAC050973 "Load RAPID module" under "Operations on RAPID task").
        self.ctl.access.need_held(req.session, self.ctl.rapid.opmode, "loading a module")


class Rws2Routes(Routes):
    """RWS 2.0, RobotWare 7."""

    dialect = "rw7"
    ctrlstate_path = "/rw/panel/ctrl-state"
    rwversion = "7.10.0.0"

    def check_headers(self, method: str, path: str, params: dict[str, str],
                      headers: dict[str, str]) -> None:
        if path == "/logout" or (path.startswith("/fileservice/") and method != "POST"):
            return
        accept = headers.get("accept", "")
        if "application/hal+json" not in accept or "v=2.0" not in accept:
            raise HttpError(406, "RWS 2.0 wants Accept: application/hal+json;v=2.0")
        if method == "POST":
            ctype = headers.get("content-type", "")
            if "application/x-www-form-urlencoded" not in ctype or "v=2.0" not in ctype:
                raise HttpError(415, "RWS 2.0 wants application/x-www-form-urlencoded;v=2.0")

    def symbol_key(self, path: str) -> tuple[str, str, str] | None:
        prefix = "/rw/rapid/symbol/RAPID/"
        parts = path[len(prefix):].split("/") if path.startswith(prefix) else []
        return (parts[0], parts[1], parts[2]) if len(parts) == 4 and parts[3] == "data" else None

    def is_set(self, req: FakeRequest) -> bool:
        return True

    def execution_action(self, req: FakeRequest) -> str | None:
        if req.method == "POST" and req.path in ("/rw/rapid/execution/start",
                                                 "/rw/rapid/execution/stop"):
            return req.path.rsplit("/", 1)[1]
        return None

    def mastership_action(self, req: FakeRequest) -> str | None:
        if req.method != "POST":
            return None
        for prefix in ("/rw/mastership/", "/rw/mastership/edit/"):
            if req.path in (prefix + "request", prefix + "release"):
                return req.path.rsplit("/", 1)[1]
        return None

    def task_request(self, req: FakeRequest) -> tuple[str, str] | None:
        prefix = "/rw/rapid/tasks/"
        rest = req.path[len(prefix):].split("/") if req.path.startswith(prefix) else []
        if len(rest) == 1 and req.method == "GET":
            return rest[0], "state"
        if len(rest) == 2 and rest[1] == "modules" and req.method == "GET":
            return rest[0], "modules"
        if len(rest) == 2 and rest[1] in ("loadmod", "activate", "deactivate") and (
                req.method == "POST"):
            return rest[0], rest[1]
        return None

    def need_write(self, req: FakeRequest) -> None:
        # RWS 2.0: a write names `mastership=implicit` to take edit mastership for the
        # call, or runs under mastership the session requested; the FlexPendant holds it
        # in manual mode until it grants RMMP.
        access, mode = self.ctl.access, self.ctl.rapid.opmode
        if req.params.get("mastership") == "implicit":
            access.need_write(req.session, mode)
        elif access.master != req.session:
            raise HttpError(403, "this operation needs mastership (mastership=implicit)",
                            CODE_NO_MASTERSHIP)
        else:
            access.need_held(req.session, mode, "this operation")

    def need_load(self, req: FakeRequest) -> None:
        self.need_write(req)


def routes_for(ctl: FakeController) -> Routes:
    """The routes of the controller's dialect."""
    return Rws1Routes(ctl) if ctl.dialect == "rw6" else Rws2Routes(ctl)
