"""The fake controller's resources: what each answers, for both dialects.

`Routes` dispatches an authenticated request to its resource; the dialects
(`fake_dialects`) say where each resource lives and how an action is named. Who may
write is `fake_access`'s job, RAPID's is `fake_rapid`'s, files and modules
`fake_program`'s.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from drivers.abb.rws import rapid_values as rv
from drivers.abb.rws.dialect import START_FORM
from drivers.abb.rws.fake_wire import (
    CODE_BAD_VALUE,
    CODE_NOT_FOUND,
    RMMP_NO_REQUEST,
    Body,
    FakeRequest,
    HttpError,
    RawBody,
    Resources,
    state,
)

if TYPE_CHECKING:
    from drivers.abb.rws.fake import FakeController

MECHUNIT = "/rw/motionsystem/mechunits/ROB_1"
Reply = tuple[int, Body]
Handler = Callable[[FakeRequest], Reply]


class Routes:
    """What both dialects share; a subclass says where each resource lives."""

    dialect = ""
    ctrlstate_path = ""
    rwversion = ""

    def __init__(self, ctl: FakeController) -> None:
        self.ctl = ctl

    # --- dispatch ----------------------------------------------------------------------
    def check_headers(self, method: str, path: str, params: dict[str, str],
                      headers: dict[str, str]) -> None:
        """Refuse a request the dialect does not accept (before routing)."""

    def route(self, req: FakeRequest) -> Reply:
        exact = self.exact().get((req.method, req.path))
        if exact is not None:
            return exact(req)
        if req.path.startswith("/fileservice/"):
            return self.files(req)
        for matcher in self.matchers():
            reply = matcher(req)
            if reply is not None:
                return reply
        raise HttpError(404, f"no resource {req.method} {req.path}", CODE_NOT_FOUND)

    def exact(self) -> dict[tuple[str, str], Handler]:
        return {
            ("GET", "/logout"): self.logout,
            ("GET", "/rw/system"): self.system,
            ("GET", MECHUNIT + "/jointtarget"): self.jointtarget,
            ("GET", MECHUNIT + "/robtarget"): self.robtarget,
            ("GET", self.ctrlstate_path): self.controller_state,
            ("GET", "/rw/panel/opmode"): self.operation_mode,
            ("GET", "/rw/rapid/execution"): self.execution_state,
            ("GET", "/rw/rapid/tasks"): self.tasks,
            ("GET", "/users/rmmp"): self.rmmp_state,
            ("GET", "/users/rmmp/poll"): self.rmmp_poll,
            ("POST", "/users/rmmp"): self.rmmp_post,
        }

    def matchers(self) -> list[Callable[[FakeRequest], Reply | None]]:
        return [self.symbol, self.execution, self.mastership, self.task_action]

    # --- resources ---------------------------------------------------------------------
    def logout(self, req: FakeRequest) -> Reply:
        self.ctl.sessions.logout(req.session)
        return 204, None

    def system(self, req: FakeRequest) -> Reply:
        """RobotWare's identity (3HAC050973, "Get system information")."""
        fields = {"name": "StationFake", "rwversion": self.rwversion,
                  "rwversionname": self.rwversion.rsplit(".", 1)[0],
                  "sysid": "{00000000-0000-0000-0000-000000000120}",
                  "starttm": self.ctl.started_at}
        return 200, Resources("/rw/system/", "sys", [state("sys-system", "system", **fields)])

    def jointtarget(self, req: FakeRequest) -> Reply:
        joints = self.ctl.rapid.read_state().joints_deg
        fields = {f"rax_{i + 1}": _num(v) for i, v in enumerate(joints)}
        fields.update({f"eax_{c}": rv.EXTAX_UNUSED for c in "abcdef"})
        return 200, Resources("/rw/motionsystem/", "ms", [state("ms-jointtarget", "ROB_1",
                                                                **fields)])

    def robtarget(self, req: FakeRequest) -> Reply:
        params = req.params
        if params.get("coordinate") not in ("Base", "World", "Tool", "Wobj"):
            raise HttpError(400, "coordinate must be Base, World, Tool or Wobj")
        if params.get("tool", "tool0") != "tool0" or params.get("wobj", "wobj0") != "wobj0":
            raise HttpError(400, "the fake knows only tool0 and wobj0", CODE_NOT_FOUND)
        if params["coordinate"] != "Base":
            raise HttpError(400, "the fake reports coordinate=Base only")
        st = self.ctl.rapid.read_state()
        fields = dict(zip(("x", "y", "z"), (_num(v) for v in st.flange_mm), strict=True))
        fields.update({f"q{i + 1}": _num(v) for i, v in enumerate(st.orient_quat)})
        conf = zip(("cf1", "cf4", "cf6", "cfx"), st.confdata(), strict=True)
        fields.update({name: str(value) for name, value in conf})
        fields.update({f"eax{c}": rv.EXTAX_UNUSED for c in "abcdef"})
        return 200, Resources("/rw/motionsystem/", "ms", [state("ms-robtargets", "ROB_1",
                                                                **fields)])

    def controller_state(self, req: FakeRequest) -> Reply:
        fields = {"ctrlstate": self.ctl.rapid.ctrlstate}
        return 200, Resources("/rw/panel/", "pnl", [state("pnl-ctrlstate", "ctrlstate",
                                                          **fields)])

    def operation_mode(self, req: FakeRequest) -> Reply:
        fields = {"opmode": self.ctl.rapid.opmode}
        return 200, Resources("/rw/panel/", "pnl", [state("pnl-opmode", "opmode", **fields)])

    def execution_state(self, req: FakeRequest) -> Reply:
        fields = {"ctrlexecstate": "running" if self.ctl.rapid.running else "stopped",
                  "cycle": "forever"}
        return 200, Resources("/rw/rapid/", "rap", [state("rap-execution", "execution",
                                                          **fields)])

    def tasks(self, req: FakeRequest) -> Reply:
        """The task list (3HAC050973, "Get RAPID tasks"): one motion task, active."""
        rapid = self.ctl.rapid
        fields = {"name": rapid.task, "type": "normal", "taskstate": "started",
                  "excstate": "started" if rapid.running else "stopped", "active": "On",
                  "motiontask": "TRUE"}
        return 200, Resources("/rw/rapid/", "rap", [state("rap-task-li", rapid.task,
                                                          **fields)])

    def rmmp_post(self, req: FakeRequest) -> Reply:
        """Request RMMP: ACCEPTED(202); `action=cancel`: NO_CONTENT(204)."""
        if req.params.get("action") == "cancel":
            self.ctl.access.cancel_rmmp(req.session)
            return 204, None
        if "action" in req.params:
            raise HttpError(400, f"no RMMP action {req.params['action']!r} for a remote client",
                            CODE_BAD_VALUE)
        self.ctl.access.request_rmmp(req.session, req.form.get("privilege", ""))
        return 202, None

    def rmmp_poll(self, req: FakeRequest) -> Reply:
        status = self.ctl.access.poll_rmmp(req.session)
        fields = {"status": status}
        if status == "NO SUCH REQUEST":
            fields = {"code": str(RMMP_NO_REQUEST), **fields}
        return 200, Resources("/users/rmmp/poll/", "user", [state("user-rmmp-poll", "state",
                                                                  **fields)])

    def rmmp_state(self, req: FakeRequest) -> Reply:
        privilege, mine = self.ctl.access.rmmp_state(req.session)
        fields = {"userid": "0", "alias": "", "location": "", "application": "",
                  "privilege": privilege, "rmmpheldbyme": "true" if mine else "false"}
        return 200, Resources("/users/rmmp/", "user", [state("user-rmmp", "state", **fields)])

    def files(self, req: FakeRequest) -> Reply:
        path = req.path[len("/fileservice/"):]
        program = self.ctl.program
        if req.method == "PUT":
            return program.put(path, req.body), None
        if req.method == "DELETE":
            program.delete(path)
            return 204, None
        if req.method == "GET":
            if program.is_dir(path):
                return 200, program.listing(path)
            return 200, RawBody(program.get(path), "text/plain")
        raise HttpError(405, f"fileservice takes GET, PUT or DELETE, not {req.method}")

    def modules(self, task: str) -> Reply:
        return 200, self.ctl.program.module_states(task)

    def symbol(self, req: FakeRequest) -> Reply | None:
        key = self.symbol_key(req.path)
        if key is None:
            return None
        if req.method == "GET":
            title = "RAPID/" + "/".join(key)
            value = self.ctl.rapid.value(key)
            return 200, Resources("/rw/rapid/", "rap", [state("rap-data", title, value=value)])
        if req.method == "POST" and self.is_set(req):
            self.need_write(req)
            self.ctl.rapid.write(key, req.form.get("value"))
            return 204, None
        return None

    def execution(self, req: FakeRequest) -> Reply | None:
        action = self.execution_action(req)
        if action is None:
            return None
        self.need_write(req)
        if action == "start":
            self.ctl.rapid.start(req.form, list(START_FORM))
        else:
            self.ctl.rapid.stop(req.form)
        return 204, None

    def mastership(self, req: FakeRequest) -> Reply | None:
        action = self.mastership_action(req)
        if action is None:
            return None
        if action == "request":
            self.ctl.access.request(req.session, self.ctl.rapid.opmode)
        else:
            self.ctl.access.release(req.session)
        return 204, None

    def task_action(self, req: FakeRequest) -> Reply | None:
        found = self.task_request(req)
        if found is None:
            return None
        task, action = found
        if task != self.ctl.rapid.task:
            raise HttpError(400, f"no RAPID task {task}", CODE_NOT_FOUND)
        if action == "modules":
            return self.modules(task)
        if action == "loadmod":
            self.need_load(req)
            self.ctl.program.load(task, req.form.get("modulepath", ""),
                                  req.form.get("replace") == "true", self.ctl.rapid.running)
            return 204, None
        if action in ("activate", "deactivate"):
            self.need_write(req)
            return 204, None
        if action == "state":
            return self.tasks(req)
        return None

    # --- what a subclass says ----------------------------------------------------------
    def symbol_key(self, path: str) -> tuple[str, str, str] | None:
        raise NotImplementedError

    def is_set(self, req: FakeRequest) -> bool:
        raise NotImplementedError

    def execution_action(self, req: FakeRequest) -> str | None:
        raise NotImplementedError

    def mastership_action(self, req: FakeRequest) -> str | None:
        raise NotImplementedError

    def task_request(self, req: FakeRequest) -> tuple[str, str] | None:
        raise NotImplementedError

    def need_write(self, req: FakeRequest) -> None:
        raise NotImplementedError

    def need_load(self, req: FakeRequest) -> None:
        raise NotImplementedError


def _num(value: float) -> str:
    return repr(float(value))
