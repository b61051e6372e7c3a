"""A fake ABB controller serving RWS 1.0 (RW6) or RWS 2.0 (RW7) on a loopback socket.

It speaks the real wire: RW6 is HTTP with Digest auth (RFC 7616 server side, `digest.py`)
and `?json=1` replies; RW7 is HTTPS (a throwaway CA and certificate from
`drivers.abb.tls`) with Basic auth, `application/hal+json;v=2.0` replies and mastership
on writes. Both hand out the `-http-session-` / `ABBCX` session cookies and cap the
number of sessions like a controller (503 when full).

The virtual cell owns the robot: `state_fn()` returns its state at the moment of each
request (a `drivers.abb.robot_state.RobotState`, or (joints_deg[6], flange_mm[3][,
orient_quat[4][, cfx]])), and `move_fn(target_joints_deg)` animates a move and returns
when it is done. The fake holds the StationMove RAPID data and runs the module's main
loop in a thread (only while RAPID "runs"): when a client bumps sm_req_seq it checks the
target against the module's axis limits, calls `move_fn`, and sets sm_status, sm_error
and sm_ack_seq exactly as StationMove.mod does.

Each resource answers with the fields RobotWare returns, `_type` and `_title` included:
jointtarget rax_1..rax_6 and eax_a..eax_f; robtarget x, y, z, q1..q4 (the state's unit
quaternion, identity if it gives none), cf1, cf4, cf6, cfx and the external axes, which a
RobotWare 6 robtarget names eaxa..eaxf (no underscore, unlike the jointtarget; as
abb-robot-client and other clients tested on real controllers read them; the RWS
manual's XML sample shows eax_a) and 9E+09 when unused.

Fault injection: `inject_status(503, count=1)` answers the next requests with that
status; `expire_sessions()` forgets every session and nonce (the next request gets 401);
`fail_next_move(msg)` makes the next move report a RAPID error.
"""

from __future__ import annotations

import base64
import contextlib
import hmac
import json
import logging
import secrets
import socket
import ssl
import tempfile
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

from drivers.abb import rapid
from drivers.abb.robot_state import RobotState, as_state
from drivers.abb.rws import rapid_values as rv
from drivers.abb.rws.dialect import START_FORM, dialect_for
from drivers.abb.rws.digest import REALM, DigestServer
from drivers.abb.rws.fake_program import ProgramRefused, ProgramStore
from drivers.abb.tls import TlsFiles, make_tls_files, server_context

log = logging.getLogger("drivers.abb.rws.fake")

StateFn = Callable[[], RobotState | Sequence[Any]]
MoveFn = Callable[[Sequence[float]], None]

# Controller-style return codes in error bodies (the fake's own; real codes vary).
CODE_NOT_FOUND = -1073445859
CODE_BAD_VALUE = -1073445857
CODE_NO_MASTERSHIP = -1073445876
CODE_MOTORS_OFF = -1073442816
CODE_BUSY = -1073445865
MECHUNIT = "/rw/motionsystem/mechunits/ROB_1"


@dataclass
class FakeStats:
    """Counters tests read to see what happened on the wire."""

    requests: int = 0
    challenges: int = 0  # 401 answers sent
    logins: int = 0  # requests authenticated by credentials (not by session cookie)
    sessions_created: int = 0
    logouts: int = 0
    injected: int = 0  # injected fault answers sent
    moves: int = 0  # move requests handled by the RAPID loop


@dataclass(frozen=True)
class _Request:
    """One authenticated request, as a route handler sees it."""

    method: str
    path: str
    params: dict[str, str]  # the query
    form: dict[str, str]  # the url-encoded body
    session: str  # the session token


class _HttpError(Exception):
    def __init__(self, status: int, msg: str, code: int | None = None) -> None:
        super().__init__(msg)
        self.status, self.msg, self.code = status, msg, code


class FakeController(ProgramStore):
    """An RWS controller on 127.0.0.1; see the module docstring (its files and modules:
    `drivers.abb.rws.fake_program`)."""

    def __init__(
        self,
        dialect: str,
        state_fn: StateFn,
        move_fn: MoveFn | None = None,
        user: str | None = None,
        password: str | None = None,
        host: str = "127.0.0.1",
        port: int = 0,
        *,
        rapid_running: bool = True,
        task: str = rapid.TASK,
        module: str = rapid.MODULE,
        max_sessions: int = 70,
    ) -> None:
        if dialect not in ("rw6", "rw7"):
            raise ValueError(f"dialect must be 'rw6' or 'rw7', got {dialect!r}")
        self.dialect = dialect
        self._rws = dialect_for(6 if dialect == "rw6" else 7)
        self.user = self._rws.default_user if user is None else user
        self._password = self._rws.default_password if password is None else password
        self._host, self._port = host, port
        self._state_fn, self._move_fn = state_fn, move_fn
        self.task, self.module = task, module
        self.max_sessions = max_sessions
        self.stats = FakeStats()

        self._lock = threading.RLock()
        self._cond = threading.Condition(self._lock)
        self._digest = DigestServer({self.user: self._password}, realm=REALM)
        self._sessions: dict[str, str] = {}  # token -> ABBCX id
        self._master: str | None = None  # session holding explicit (edit) mastership
        self._faults: deque[int] = deque()
        self._fail_next: str | None = None
        self._moving = False
        self._ctrlstate = "motoron"
        self._opmode = "AUTO"
        self._running = rapid_running
        self._vars: dict[tuple[str, str, str], list[str]] = {}
        for name, (dattyp, value) in rapid.DECLARATIONS.items():
            self._vars[(task, module, name)] = [dattyp, value]
        self.init_program(task, module)

        self._server: ThreadingHTTPServer | None = None
        self._threads: list[threading.Thread] = []
        self._conns: set[socket.socket] = set()
        self._stopping = False
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._tls: TlsFiles | None = None
        self._ssl: ssl.SSLContext | None = None

    # --- lifetime --------------------------------------------------------------------
    def start(self) -> FakeController:
        """Bind, (RW7) make the certificate, and serve in background threads."""
        if self._server is not None:
            return self
        if self.dialect == "rw7":
            self._tmp = tempfile.TemporaryDirectory(prefix="fake-rws-tls-")
            self._tls = make_tls_files(self._tmp.name, hosts=_cert_hosts(self._host))
            self._ssl = server_context(self._tls)
        handler = type("Handler", (_Handler,), {"fake": self})
        server = _Server((self._host, self._port), handler)
        server.fake = self
        self._server = server
        self._stopping = False
        serve = threading.Thread(
            target=server.serve_forever, args=(0.05,), name="fake-rws-http", daemon=True
        )
        loop = threading.Thread(target=self._rapid_loop, name="fake-rws-rapid", daemon=True)
        self._threads = [serve, loop]
        for thread in self._threads:
            thread.start()
        log.debug("fake %s controller at %s", self.dialect, self.url)
        return self

    def stop(self) -> None:
        """Stop serving, drop open connections, wait for a move in progress to end."""
        if self._server is None:
            return
        with self._cond:
            self._stopping = True
            self._cond.notify_all()
        self._server.shutdown()
        with self._lock:
            conns = list(self._conns)
        for conn in conns:
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)
        self._server.server_close()
        for thread in self._threads:
            thread.join(timeout=10.0)
        self._server = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def __enter__(self) -> FakeController:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def url(self) -> str:
        """`http://127.0.0.1:PORT` (rw6) or `https://127.0.0.1:PORT` (rw7)."""
        if self._server is None:
            raise RuntimeError("fake controller not started")
        port = self._server.server_address[1]
        host = f"[{self._host}]" if ":" in self._host else self._host
        return f"{self._rws.scheme}://{host}:{port}"

    @property
    def ca_file(self) -> Path | None:
        """RW7: the PEM CA certificate that signed the server certificate (trust this)."""
        return self._tls.ca_cert if self._tls else None

    # --- controller state and fault injection ----------------------------------------
    def inject_status(self, status: int, count: int = 1) -> None:
        """Answer the next `count` requests with HTTP `status` (before authentication)."""
        with self._lock:
            self._faults.extend([int(status)] * int(count))

    def expire_sessions(self) -> None:
        """Forget all sessions and nonces: the next request is answered 401."""
        with self._lock:
            self._sessions.clear()
            self._master = None
            self._digest.forget_nonces()

    def fail_next_move(self, message: str = "simulated motion error") -> None:
        """Make the next move request end with sm_status = error and this sm_error."""
        with self._lock:
            self._fail_next = message

    def set_controller_state(self, state: str) -> None:
        with self._lock:
            self._ctrlstate = state

    def set_operation_mode(self, mode: str) -> None:
        with self._lock:
            self._opmode = mode

    def set_rapid_running(self, running: bool) -> None:
        with self._cond:
            self._running = bool(running)
            self._cond.notify_all()

    @property
    def rapid_running(self) -> bool:
        with self._lock:
            return self._running

    @property
    def moving(self) -> bool:
        with self._lock:
            return self._moving

    @property
    def session_count(self) -> int:
        with self._lock:
            return len(self._sessions)

    def rapid_value(self, name: str, module: str | None = None, task: str | None = None) -> str:
        """Current RAPID text of a variable (StationMove's by default)."""
        with self._lock:
            return self._vars[(task or self.task, module or self.module, name)][1]

    def set_rapid_value(
        self,
        name: str,
        value: str,
        dattyp: str = "num",
        module: str | None = None,
        task: str | None = None,
    ) -> None:
        """Declare or set a RAPID variable as the controller's program would."""
        with self._cond:
            self._vars[(task or self.task, module or self.module, name)] = [dattyp, value]
            self._cond.notify_all()

    def wait_idle(self, timeout_s: float = 10.0) -> bool:
        """Wait until no move is in progress or pending; False on timeout."""
        deadline = time.monotonic() + timeout_s
        with self._cond:
            while self._moving or (self._running and self._pending()):
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self._cond.wait(left)
        return True

    # --- the RAPID main loop of StationMove -------------------------------------------
    def _var(self, name: str) -> str:
        return self._vars[(self.task, self.module, name)][1]

    def _set_var(self, name: str, value: str) -> None:
        self._vars[(self.task, self.module, name)][1] = value

    def _pending(self) -> bool:
        return self._var(rapid.REQ_SEQ) != self._var(rapid.ACK_SEQ)

    def _rapid_loop(self) -> None:
        while True:
            with self._cond:
                while not self._stopping and not (self._running and self._pending()):
                    self._cond.wait()
                if self._stopping:
                    return
                seq = self._var(rapid.REQ_SEQ)
                target_text = self._var(rapid.TARGET)
                failure, self._fail_next = self._fail_next, None
                self._set_var(rapid.ERROR, '""')
                self.stats.moves += 1
                try:
                    target = rv.parse_jointtarget(target_text)
                    why = rapid.check_target(target)
                except ValueError as exc:
                    target, why = (), f"bad sm_target: {exc}"[:80]
                if why or failure:
                    self._set_var(rapid.ERROR, rv.format_string((why or failure or "")[:80]))
                    self._set_var(rapid.STATUS, str(rapid.STATUS_ERROR))
                    self._set_var(rapid.ACK_SEQ, seq)
                    self._cond.notify_all()
                    continue
                self._set_var(rapid.STATUS, str(rapid.STATUS_MOVING))
                self._moving = True
            status, error = rapid.STATUS_IDLE, ""
            try:
                if self._move_fn is not None:
                    self._move_fn(target)
            except Exception as exc:  # the virtual cell refused or failed the move
                status, error = rapid.STATUS_ERROR, f"MoveAbsJ failed: {exc}"[:80]
            with self._cond:
                self._set_var(rapid.ERROR, rv.format_string(error))
                self._set_var(rapid.STATUS, str(status))
                self._set_var(rapid.ACK_SEQ, seq)
                self._moving = False
                self._cond.notify_all()

    # --- HTTP ------------------------------------------------------------------------
    @property
    def tls_context(self) -> ssl.SSLContext | None:
        """The server's TLS context (RobotWare 7), None for plain HTTP (RobotWare 6)."""
        return self._ssl

    def track_connection(self, raw: socket.socket) -> None:
        """A client connected: stop() closes it if it is still open."""
        with self._lock:
            self._conns.add(raw)

    def forget_connection(self, raw: socket.socket) -> None:
        with self._lock:
            self._conns.discard(raw)

    def handle(self, h: _Handler) -> None:
        """Answer one HTTP request (called by the server's handler threads)."""
        length = int(h.headers.get("Content-Length") or 0)
        raw = h.rfile.read(length) if length else b""
        body = raw.decode("utf-8", "replace")
        split = urlsplit(h.path)
        params = {k: v[-1] for k, v in parse_qs(split.query, keep_blank_values=True).items()}
        form = {k: v[-1] for k, v in parse_qs(body, keep_blank_values=True).items()}
        path = unquote(split.path)
        with self._lock:
            self.stats.requests += 1
            fault = self._faults.popleft() if self._faults else None
            if fault is not None:
                self.stats.injected += 1
        if fault is not None:
            self._send_error(h, _HttpError(fault, "injected fault", CODE_BUSY))
            return
        cookies: list[str] = []
        try:
            session = self._authenticate(h, cookies)
            if session is None:
                return
            self._check_headers(h, params)
            program = self.route_program(h.command, path, params,
                                         form if h.command == "POST" else {}, raw, session)
            status, doc = program if program is not None else self._route(
                h.command, path, params, form, session)
        except _HttpError as err:
            self._send_error(h, err, cookies)
            return
        except ProgramRefused as refused:
            code = {"busy": CODE_BUSY, "not_found": CODE_NOT_FOUND, "bad_value": CODE_BAD_VALUE,
                    "no_mastership": CODE_NO_MASTERSHIP}[refused.kind]
            self._send_error(h, _HttpError(refused.status, refused.message, code), cookies)
            return
        except Exception as exc:  # a bug in the fake or in state_fn: a 500, not a hang
            log.exception("fake RWS failed on %s %s", h.command, path)
            self._send_error(h, _HttpError(500, f"fake controller error: {exc}"), cookies)
            return
        self._send(h, status, doc, cookies)

    def _authenticate(self, h: _Handler, cookies: list[str]) -> str | None:
        token = _cookie(h.headers.get("Cookie", ""), "-http-session-")
        with self._lock:
            if token is not None and token in self._sessions:
                return token
        header = h.headers.get("Authorization")
        stale = False
        if self.dialect == "rw6":
            result = self._digest.verify(h.command, h.path, header)
            ok, stale = result.ok, result.stale
        else:
            ok = self._basic_ok(header)
        if not ok:
            with self._lock:
                self.stats.challenges += 1
            if self.dialect == "rw6":
                challenge = self._digest.challenge(stale=stale)
            else:
                challenge = f'Basic realm="{REALM}"'
            err = _HttpError(401, "authentication required")
            self._send_error(h, err, extra=[("WWW-Authenticate", challenge)])
            return None
        with self._lock:
            self.stats.logins += 1
            if len(self._sessions) >= self.max_sessions:
                raise _HttpError(503, "too many sessions", CODE_BUSY)
            token = secrets.token_urlsafe(24)
            abbcx = str(secrets.randbelow(10**9))
            self._sessions[token] = abbcx
            self.stats.sessions_created += 1
        secure = "; Secure" if self.dialect == "rw7" else ""
        cookies.append(f"-http-session-={token}; Path=/; HttpOnly{secure}")
        cookies.append(f"ABBCX={abbcx}; Path=/; HttpOnly{secure}")
        return token

    def _basic_ok(self, header: str | None) -> bool:
        if not header or not header.startswith("Basic "):
            return False
        try:
            user, _, password = base64.b64decode(header[6:], validate=True).decode().partition(":")
        except (ValueError, UnicodeDecodeError):
            return False
        return hmac.compare_digest(user.encode(), self.user.encode()) and hmac.compare_digest(
            password.encode(), self._password.encode()
        )

    def _check_headers(self, h: _Handler, params: dict[str, str]) -> None:
        if self.dialect == "rw6":
            if h.path != "/logout" and params.get("json") != "1":
                raise _HttpError(400, "this fake serves JSON only: add json=1 to the query")
            return
        accept = h.headers.get("Accept", "")
        if h.path != "/logout" and ("application/hal+json" not in accept or "v=2.0" not in accept):
            raise _HttpError(406, "RWS 2.0 wants Accept: application/hal+json;v=2.0")
        if h.command == "POST":
            ctype = h.headers.get("Content-Type", "")
            if "application/x-www-form-urlencoded" not in ctype or "v=2.0" not in ctype:
                raise _HttpError(415, "RWS 2.0 wants application/x-www-form-urlencoded;v=2.0")

    # -- routes: (method, path) -> handler, then the routes matched by pattern -------------
    def _route(
        self, method: str, path: str, params: dict[str, str], form: dict[str, str], session: str
    ) -> tuple[int, Any]:
        request = _Request(method, path, params, form, session)
        exact = self._exact_routes().get((method, path))
        if exact is not None:
            return exact(request)
        for route in (self._symbol_route, self._execution_route, self._mastership_route):
            reply = route(request)
            if reply is not None:
                return reply
        raise _HttpError(404, f"no resource {method} {path}", CODE_NOT_FOUND)

    def _exact_routes(self) -> dict[tuple[str, str], Callable[[_Request], tuple[int, Any]]]:
        """The resources at fixed paths (the controller state's path is the dialect's)."""
        ctrlstate = "/rw/panel/ctrlstate" if self.dialect == "rw6" else "/rw/panel/ctrl-state"
        return {
            ("GET", "/logout"): self._logout,
            ("GET", MECHUNIT + "/jointtarget"): self._jointtarget,
            ("GET", MECHUNIT + "/robtarget"): self._robtarget,
            ("GET", ctrlstate): self._controller_state,
            ("GET", "/rw/panel/opmode"): self._operation_mode,
            ("GET", "/rw/rapid/execution"): self._execution_state,
        }

    def _logout(self, request: _Request) -> tuple[int, Any]:
        with self._lock:
            self._sessions.pop(request.session, None)
            if self._master == request.session:
                self._master = None
            self.stats.logouts += 1
        return 204, None

    def _jointtarget(self, request: _Request) -> tuple[int, Any]:
        joints = self._read_state().joints_deg
        fields = {f"rax_{i + 1}": _num(v) for i, v in enumerate(joints)}
        fields.update({f"eax_{c}": rv.EXTAX_UNUSED for c in "abcdef"})
        return 200, self._doc("/rw/motionsystem/", "ms-jointtarget", "ROB_1", fields)

    def _robtarget(self, request: _Request) -> tuple[int, Any]:
        params = request.params
        if params.get("coordinate") not in ("Base", "World", "Tool", "Wobj"):
            raise _HttpError(400, "coordinate must be Base, World, Tool or Wobj")
        if params.get("tool", "tool0") != "tool0" or params.get("wobj", "wobj0") != "wobj0":
            raise _HttpError(400, "the fake knows only tool0 and wobj0", CODE_NOT_FOUND)
        if params["coordinate"] != "Base":
            raise _HttpError(400, "the fake reports coordinate=Base only")
        state = self._read_state()
        fields = dict(zip(("x", "y", "z"), (_num(v) for v in state.flange_mm), strict=True))
        fields.update({f"q{i + 1}": _num(v) for i, v in enumerate(state.orient_quat)})
        conf = zip(("cf1", "cf4", "cf6", "cfx"), state.confdata(), strict=True)
        fields.update({name: str(value) for name, value in conf})
        fields.update({f"eax{c}": rv.EXTAX_UNUSED for c in "abcdef"})
        return 200, self._doc("/rw/motionsystem/", "ms-robtargets", "ROB_1", fields)

    def _controller_state(self, request: _Request) -> tuple[int, Any]:
        with self._lock:
            fields = {"ctrlstate": self._ctrlstate}
        return 200, self._doc("/rw/panel/", "pnl-ctrlstate", "ctrlstate", fields)

    def _operation_mode(self, request: _Request) -> tuple[int, Any]:
        with self._lock:
            fields = {"opmode": self._opmode}
        return 200, self._doc("/rw/panel/", "pnl-opmode", "opmode", fields)

    def _execution_state(self, request: _Request) -> tuple[int, Any]:
        with self._lock:
            state = "running" if self._running else "stopped"
        fields = {"ctrlexecstate": state, "cycle": "forever"}
        return 200, self._doc("/rw/rapid/", "rap-execution", "execution", fields)

    def _symbol_route(self, request: _Request) -> tuple[int, Any] | None:
        """A RAPID variable: read (GET) or set (POST; RW6: action=set)."""
        symbol = self._symbol_key(request.path)
        if symbol is None:
            return None
        if request.method == "GET":
            with self._lock:
                entry = self._vars.get(symbol)
            if entry is None:
                raise _HttpError(400, f"no RAPID symbol {'/'.join(symbol)}", CODE_NOT_FOUND)
            title = "RAPID/" + "/".join(symbol)
            return 200, self._doc("/rw/rapid/", "rap-data", title, {"value": entry[1]})
        if request.method == "POST" and (self.dialect != "rw6"
                                         or request.params.get("action") == "set"):
            self._need_mastership(request.params, request.session)
            self._write_symbol(symbol, request.form.get("value"))
            return 204, None
        return None

    def _execution_route(self, request: _Request) -> tuple[int, Any] | None:
        """Start or stop the RAPID program."""
        execution = self._execution_action(request.method, request.path, request.params)
        if execution is None:
            return None
        self._need_mastership(request.params, request.session)
        form = request.form
        if execution == "start":
            missing = [k for k in START_FORM if k not in form]
            if missing:
                raise _HttpError(400, f"start needs {', '.join(missing)}", CODE_BAD_VALUE)
            with self._cond:
                if self._ctrlstate != "motoron":
                    raise _HttpError(400, "motors are off", CODE_MOTORS_OFF)
                self._running = True
                self._cond.notify_all()
        else:
            if "stopmode" not in form:
                raise _HttpError(400, "stop needs stopmode", CODE_BAD_VALUE)
            self.set_rapid_running(False)
        return 204, None

    def _mastership_route(self, request: _Request) -> tuple[int, Any] | None:
        """Request or release (edit) mastership."""
        mastership = self._mastership_action(request.method, request.path, request.params)
        if mastership is None:
            return None
        with self._lock:
            if mastership == "request":
                if self._master not in (None, request.session):
                    raise _HttpError(403, "mastership held by another client", CODE_NO_MASTERSHIP)
                self._master = request.session
            elif self._master == request.session:
                self._master = None
        return 204, None

    def _symbol_key(self, path: str) -> tuple[str, str, str] | None:
        rw6 = self.dialect == "rw6"
        prefix = "/rw/rapid/symbol/data/RAPID/" if rw6 else "/rw/rapid/symbol/RAPID/"
        if not path.startswith(prefix):
            return None
        parts = path[len(prefix):].split("/")
        if self.dialect == "rw7":
            if len(parts) != 4 or parts[3] != "data":
                return None
            parts = parts[:3]
        if len(parts) != 3:
            return None
        return parts[0], parts[1], parts[2]

    def _execution_action(self, method: str, path: str, params: dict[str, str]) -> str | None:
        if method != "POST":
            return None
        if self.dialect == "rw6":
            if path == "/rw/rapid/execution" and params.get("action") in ("start", "stop"):
                return params["action"]
            return None
        if path in ("/rw/rapid/execution/start", "/rw/rapid/execution/stop"):
            return path.rsplit("/", 1)[1]
        return None

    def _mastership_action(self, method: str, path: str, params: dict[str, str]) -> str | None:
        if method != "POST":
            return None
        if self.dialect == "rw6":
            if path.startswith("/rw/mastership") and params.get("action") in ("request", "release"):
                return params["action"]
            return None
        for prefix in ("/rw/mastership/", "/rw/mastership/edit/"):
            if path in (prefix + "request", prefix + "release"):
                return path.rsplit("/", 1)[1]
        return None

    def _need_mastership(self, params: dict[str, str], session: str) -> None:
        if self.dialect == "rw6":
            return
        with self._lock:
            if params.get("mastership") == "implicit" and self._master in (None, session):
                return
            if self._master == session:
                return
        raise _HttpError(403, "this operation needs mastership (mastership=implicit)",
                         CODE_NO_MASTERSHIP)

    def _write_symbol(self, key: tuple[str, str, str], value: str | None) -> None:
        with self._cond:
            entry = self._vars.get(key)
            if entry is None:
                raise _HttpError(400, f"no RAPID symbol {'/'.join(key)}", CODE_NOT_FOUND)
            if value is None:
                raise _HttpError(400, "missing form field 'value'", CODE_BAD_VALUE)
            dattyp = entry[0]
            try:
                if dattyp == "num":
                    value = rv.format_num(rv.parse_num(value))
                elif dattyp == "jointtarget":
                    rv.parse_jointtarget(value)
                elif dattyp == "string":
                    if not (value.startswith('"') and value.endswith('"') and len(value) >= 2):
                        raise ValueError("a string value must be in double quotes")
                    if len(rv.parse_string(value)) > 80:
                        raise ValueError("RAPID strings hold at most 80 characters")
                elif dattyp == "bool" and value not in ("TRUE", "FALSE"):
                    raise ValueError("a bool is TRUE or FALSE")
            except ValueError as exc:
                raise _HttpError(400, f"bad {dattyp} value: {exc}", CODE_BAD_VALUE) from None
            entry[1] = value
            self._cond.notify_all()

    def _read_state(self) -> RobotState:
        return as_state(self._state_fn())

    def _doc(self, base: str, type_: str, title: str, fields: dict[str, str]) -> dict[str, Any]:
        state = {"_type": type_, "_title": title, **fields}
        links = {"base": {"href": f"{self.url}{base}"}}
        if self.dialect == "rw6":
            return {"_links": links, "_embedded": {"_type": type_.split("-")[0], "_state": [state]}}
        return {"_links": links, "state": [state]}

    def _send_error(
        self,
        h: _Handler,
        err: _HttpError,
        cookies: Sequence[str] = (),
        extra: Sequence[tuple[str, str]] = (),
    ) -> None:
        status = {"code": err.code if err.code is not None else -1, "msg": err.msg}
        if self.dialect == "rw6":
            doc: dict[str, Any] = {"_embedded": {"_type": "status", "status": status}}
        else:
            doc = {"status": status}
        self._send(h, err.status, doc, cookies, extra)

    def _send(
        self,
        h: _Handler,
        status: int,
        doc: Any,
        cookies: Sequence[str] = (),
        extra: Sequence[tuple[str, str]] = (),
    ) -> None:
        payload = b"" if doc is None else json.dumps(doc).encode("utf-8")
        h.send_response(status)
        if payload:
            ctype = "application/json" if self.dialect == "rw6" else "application/hal+json;v=2.0"
            h.send_header("Content-Type", ctype)
        h.send_header("Content-Length", str(len(payload)))
        for cookie in cookies:
            h.send_header("Set-Cookie", cookie)
        for name, value in extra:
            h.send_header(name, value)
        h.end_headers()
        if payload:
            h.wfile.write(payload)


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True
    fake: FakeController

    def handle_error(self, request: Any, client_address: Any) -> None:
        log.debug("fake RWS connection from %s ended with an error", client_address, exc_info=True)


class _Handler(BaseHTTPRequestHandler):
    protocol_version = "HTTP/1.1"
    server_version = "FakeRWS/1.0"
    timeout = 30.0  # close idle keep-alive connections
    fake: FakeController

    def setup(self) -> None:
        raw = self._raw = self.request
        self.fake.track_connection(raw)
        try:
            raw.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # no Nagle stalls
            tls = self.fake.tls_context
            if tls is not None:
                raw.settimeout(self.timeout)
                self.request = tls.wrap_socket(raw, server_side=True)
            super().setup()
        except BaseException:  # e.g. the client rejected our certificate
            self.fake.forget_connection(raw)
            raise

    def finish(self) -> None:
        try:
            super().finish()
        finally:
            self.fake.forget_connection(self._raw)

    def do_GET(self) -> None:
        self.fake.handle(self)

    def do_POST(self) -> None:
        self.fake.handle(self)

    def do_PUT(self) -> None:
        self.fake.handle(self)

    def do_DELETE(self) -> None:
        self.fake.handle(self)

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("fake RWS %s: " + format, self.address_string(), *args)


def _cookie(header: str, name: str) -> str | None:
    for part in header.split(";"):
        key, _, value = part.strip().partition("=")
        if key == name:
            return value
    return None


def _num(value: float) -> str:
    return repr(float(value))


def _cert_hosts(host: str) -> tuple[str, ...]:
    hosts = [host, "127.0.0.1", "localhost"]
    return tuple(dict.fromkeys(hosts))
