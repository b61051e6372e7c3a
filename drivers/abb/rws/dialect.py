"""The two RWS dialects: resource paths, headers and payload shapes of RWS 1.0 and 2.0.

RWS 1.0 (RobotWare 6, IRC5): HTTP with Digest auth; JSON when the query has `json=1`;
resources under `_embedded._state`; actions as `?action=...`; errors in
`_embedded.status`. Default user "Default User" / "robotics".

RWS 2.0 (RobotWare 7, OmniCore): HTTPS with Basic auth; `Accept:
application/hal+json;v=2.0` and form bodies typed `application/x-www-form-urlencoded;v=2.0`;
resources under `state`; actions as path segments (`/execution/start`); writes take
`mastership=implicit`; errors in `status`. Default user "Admin" / "robotics".

In both, values come as strings and the session lives in the `-http-session-` and
`ABBCX` cookies. References: ABB Application Manual Robot Web Services (3HAC050973-001)
and the RWS 2.0 API reference (developercenter.robotstudio.com/api/RWS); the RWS 2.0
paths match ABB's OmniCore App SDK and abb_librws's v2_0 client.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any
from urllib.parse import quote

from drivers.abb.rws.errors import RwsUsageError

MECHUNIT = "ROB_1"
START_FORM = {
    "regain": "continue",
    "execmode": "continue",
    "cycle": "forever",
    "condition": "none",
    "stopatbp": "disabled",
    "alltaskbytsp": "false",
}
STOP_FORM = {"stopmode": "stop", "usetsp": "normal"}


@dataclass(frozen=True)
class Request:
    """One RWS call: method, path, query parameters and form body (or a file's bytes)."""

    method: str
    path: str
    params: dict[str, str]
    form: dict[str, str] | None = None
    body: bytes | None = None  # a file to upload (fileservice), sent as text/plain


class Dialect:
    """What differs between RWS 1.0 and 2.0; see the module docstring."""

    rw: int
    name: str
    default_user: str
    default_password: str
    scheme: str
    auth: str  # "digest" or "basic"

    def headers(self) -> dict[str, str]:
        raise NotImplementedError

    def form_content_type(self) -> str:
        raise NotImplementedError

    def file_content_type(self) -> str:
        return "text/plain"

    def query(self, params: dict[str, str]) -> dict[str, str]:
        return dict(params)

    def states(self, doc: Any) -> list[dict[str, Any]]:
        raise NotImplementedError

    def error(self, doc: Any) -> tuple[int | None, str]:
        """(controller return code, message) from an error body, or (None, "")."""
        status = _find_status(doc)
        if status is None:
            return None, ""
        code = status.get("code")
        try:
            code = int(code) if code is not None else None
        except (TypeError, ValueError):
            code = None
        return code, str(status.get("msg", "")).strip()

    # --- resources -------------------------------------------------------------------
    def jointtarget(self) -> Request:
        return Request("GET", f"/rw/motionsystem/mechunits/{MECHUNIT}/jointtarget", {})

    def robtarget(self) -> Request:
        params = {"coordinate": "Base", "tool": "tool0", "wobj": "wobj0"}
        return Request("GET", f"/rw/motionsystem/mechunits/{MECHUNIT}/robtarget", params)

    def ctrlstate(self) -> Request:
        raise NotImplementedError

    def opmode(self) -> Request:
        return Request("GET", "/rw/panel/opmode", {})

    def execution(self) -> Request:
        return Request("GET", "/rw/rapid/execution", {})

    def read_symbol(self, task: str, module: str, name: str) -> Request:
        raise NotImplementedError

    def write_symbol(self, task: str, module: str, name: str, value: str) -> Request:
        raise NotImplementedError

    def start(self) -> Request:
        raise NotImplementedError

    def stop(self) -> Request:
        raise NotImplementedError

    def logout(self) -> Request:
        return Request("GET", "/logout", {})

    # --- the program: files and modules ---------------------------------------------
    def upload(self, remote_path: str, data: bytes) -> Request:
        """Write a file on the controller (fileservice; e.g. `$HOME/Compensated.mod`)."""
        return Request("PUT", f"/fileservice/{file_path(remote_path)}", {}, body=data)

    def load_module(self, task: str, remote_path: str, replace: bool = True) -> Request:
        raise NotImplementedError

    def modules(self, task: str) -> Request:
        raise NotImplementedError

    def mastership(self, action: str) -> Request:
        """Request or release edit mastership (RWS 1.0 needs it to load a module)."""
        raise NotImplementedError

    # --- manual mode: RMMP (RWS 1.0 manual 3HAC050973, "Operations on RMMP") ------------
    def rmmp_request(self, privilege: str = "modify") -> Request:
        """Ask the FlexPendant for manual-mode privileges (202 Accepted; then poll)."""
        return Request("POST", "/users/rmmp", {}, {"privilege": privilege})

    def rmmp_poll(self) -> Request:
        """The request's state (user-rmmp-poll: PENDING, GRANTED, ...); keeps it alive."""
        return Request("GET", "/users/rmmp/poll", {})

    def rmmp_cancel(self) -> Request:
        """Give back held or requested RMMP."""
        return Request("POST", "/users/rmmp", {"action": "cancel"}, {})


class Rws1(Dialect):
    """RWS 1.0, RobotWare 6."""

    rw = 6
    name = "rw6"
    default_user = "Default User"
    default_password = "robotics"
    scheme = "http"
    auth = "digest"

    def headers(self) -> dict[str, str]:
        return {"Accept": "application/json"}

    def form_content_type(self) -> str:
        return "application/x-www-form-urlencoded"

    def query(self, params: dict[str, str]) -> dict[str, str]:
        return {**params, "json": "1"}

    def states(self, doc: Any) -> list[dict[str, Any]]:
        return list(doc["_embedded"]["_state"])

    def ctrlstate(self) -> Request:
        return Request("GET", "/rw/panel/ctrlstate", {})

    def read_symbol(self, task: str, module: str, name: str) -> Request:
        return Request("GET", f"/rw/rapid/symbol/data/{symbol_path(task, module, name)}", {})

    def write_symbol(self, task: str, module: str, name: str, value: str) -> Request:
        path = f"/rw/rapid/symbol/data/{symbol_path(task, module, name)}"
        return Request("POST", path, {"action": "set"}, {"value": value})

    def start(self) -> Request:
        return Request("POST", "/rw/rapid/execution", {"action": "start"}, dict(START_FORM))

    def stop(self) -> Request:
        return Request("POST", "/rw/rapid/execution", {"action": "stop"}, dict(STOP_FORM))

    def load_module(self, task: str, remote_path: str, replace: bool = True) -> Request:
        return Request("POST", f"/rw/rapid/tasks/{rapid_name(task, 'task')}",
                       {"action": "loadmod"},
                       {"modulepath": remote_path, "replace": "true" if replace else "false"})

    def modules(self, task: str) -> Request:
        return Request("GET", "/rw/rapid/modules", {"task": rapid_name(task, "task")})

    def mastership(self, action: str) -> Request:
        return Request("POST", "/rw/mastership", {"action": action})


class Rws2(Dialect):
    """RWS 2.0, RobotWare 7."""

    rw = 7
    name = "rw7"
    default_user = "Admin"
    default_password = "robotics"
    scheme = "https"
    auth = "basic"

    def headers(self) -> dict[str, str]:
        return {"Accept": "application/hal+json;v=2.0"}

    def form_content_type(self) -> str:
        return "application/x-www-form-urlencoded;v=2.0"

    def file_content_type(self) -> str:
        return "text/plain;v=2.0"

    def states(self, doc: Any) -> list[dict[str, Any]]:
        return list(doc["state"])

    def ctrlstate(self) -> Request:
        return Request("GET", "/rw/panel/ctrl-state", {})

    def read_symbol(self, task: str, module: str, name: str) -> Request:
        return Request("GET", f"/rw/rapid/symbol/{symbol_path(task, module, name)}/data", {})

    def write_symbol(self, task: str, module: str, name: str, value: str) -> Request:
        path = f"/rw/rapid/symbol/{symbol_path(task, module, name)}/data"
        return Request("POST", path, {"mastership": "implicit"}, {"value": value})

    def start(self) -> Request:
        return Request(
            "POST", "/rw/rapid/execution/start", {"mastership": "implicit"}, dict(START_FORM)
        )

    def stop(self) -> Request:
        return Request(
            "POST", "/rw/rapid/execution/stop", {"mastership": "implicit"}, dict(STOP_FORM)
        )


    def load_module(self, task: str, remote_path: str, replace: bool = True) -> Request:
        return Request("POST", f"/rw/rapid/tasks/{rapid_name(task, 'task')}/loadmod",
                       {"mastership": "implicit"},
                       {"modulepath": remote_path, "replace": "true" if replace else "false"})

    def modules(self, task: str) -> Request:
        return Request("GET", f"/rw/rapid/tasks/{rapid_name(task, 'task')}/modules", {})

    def mastership(self, action: str) -> Request:
        return Request("POST", f"/rw/mastership/edit/{action}", {})


DIALECTS: dict[int, Dialect] = {6: Rws1(), 7: Rws2()}


def dialect_for(rw: int) -> Dialect:
    """The dialect of RobotWare major version `rw` (6 or 7)."""
    try:
        return DIALECTS[int(rw)]
    except (KeyError, TypeError, ValueError):
        raise RwsUsageError(f"RobotWare version must be 6 or 7, got {rw!r}") from None


def rapid_name(part: str, label: str) -> str:
    """`part`, checked to be a RAPID identifier (RwsUsageError naming `label` if not)."""
    if not part or not part.replace("_", "a").isalnum() or not part[0].isalpha():
        raise RwsUsageError(f"RAPID {label} must be a RAPID identifier, got {part!r}")
    return part


def symbol_path(task: str, module: str, name: str) -> str:
    """`RAPID/<task>/<module>/<name>`, each part URL-quoted and checked to be a RAPID name."""
    for label, part in (("task", task), ("module", module), ("name", name)):
        rapid_name(part, label)
    return "RAPID/" + "/".join(quote(p, safe="") for p in (task, module, name))


def file_path(remote_path: str) -> str:
    """A controller file path for fileservice (`$HOME/x.mod`): an environment variable
    or a plain relative path of plain names, no `..`, each part URL-quoted."""
    parts = remote_path.split("/")
    if not parts or any(p in ("", ".", "..") for p in parts) or "\\" in remote_path:
        raise RwsUsageError(f"controller file path must be like $HOME/NAME.mod, got "
                            f"{remote_path!r}")
    return "/".join(quote(p, safe="$") for p in parts)


def _find_status(doc: Any) -> dict[str, Any] | None:
    if not isinstance(doc, dict):
        return None
    if isinstance(doc.get("status"), dict):
        return doc["status"]
    embedded = doc.get("_embedded")
    if isinstance(embedded, dict) and isinstance(embedded.get("status"), dict):
        return embedded["status"]
    return None
