"""A fake ABB controller serving RWS 1.0 (RW6) or RWS 2.0 (RW7) on a loopback socket.

It speaks the real wire and refuses what a controller refuses. Its jobs, one module each:

- `fake_server`: HTTP (RW6) or HTTPS with a throwaway CA (RW7), keep-alive connections;
- `fake_sessions`: Digest (RW6) or Basic (RW7) authentication, the `-http-session-` and
  `ABBCX` cookies, the session limit (503 when full) and the idle timeout;
- `fake_access`: mastership (one writer at a time) and RMMP in manual mode, with the
  FlexPendant's operator simulated by `fake_faults.Pendant`;
- `fake_faults`: injected HTTP statuses and move failures;
- `fake_rapid`: RAPID data, execution, the task, and StationMove's main loop;
- `fake_program`: the file service and the task's modules;
- `fake_routes`: what each resource answers;
- `fake_dialects`: the two dialects' paths, media types (RW6 XHTML by default, JSON
  with `json=1`; RW7 hal+json) and actions;
- `fake_wire`: the request, refusal and reply types and their rendering.

The virtual cell owns the robot: `state_fn()` returns its state at the moment of each
request (a `drivers.abb.robot_state.RobotState`, or (joints_deg[6], flange_mm[3][,
orient_quat[4][, cfx]])), and `move_fn(target_joints_deg)` animates a move and returns
when it is done. Resources carry the fields RobotWare returns, `_type` and `_title`
included; a RobotWare 6 robtarget names its external axes eaxa..eaxf (as clients tested
on real controllers read them) and 9E+09 when unused.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any
from urllib.parse import parse_qs, unquote, urlsplit

from drivers.abb import rapid
from drivers.abb.rws.dialect import dialect_for
from drivers.abb.rws.fake_access import MANUAL_MODES, Access
from drivers.abb.rws.fake_dialects import routes_for
from drivers.abb.rws.fake_faults import Faults, Pendant
from drivers.abb.rws.fake_program import ProgramStore
from drivers.abb.rws.fake_rapid import MoveFn, Rapid, StateFn
from drivers.abb.rws.fake_server import Handler, HttpFront
from drivers.abb.rws.fake_sessions import DEFAULT_IDLE_TIMEOUT_S, Challenge, Sessions
from drivers.abb.rws.fake_wire import (
    CODE_BUSY,
    FakeRequest,
    HttpError,
    RawBody,
    render,
    render_error,
)

log = logging.getLogger("drivers.abb.rws.fake")

__all__ = ["FakeController", "FakeStats", "MoveFn", "Pendant", "StateFn"]


@dataclass
class FakeStats:
    """Counters tests read to see what happened on the wire (a snapshot)."""

    requests: int = 0
    challenges: int = 0  # 401 answers sent
    logins: int = 0  # requests authenticated by credentials (not by session cookie)
    sessions_created: int = 0
    logouts: int = 0
    sessions_expired: int = 0  # forgotten after the idle timeout
    injected: int = 0  # injected fault answers sent
    moves: int = 0  # move requests handled by the RAPID loop
    rmmp_requests: int = 0


class FakeController:
    """An RWS controller on 127.0.0.1; see the module docstring."""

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
        idle_timeout_s: float = DEFAULT_IDLE_TIMEOUT_S,
        pendant: Pendant | None = None,
    ) -> None:
        if dialect not in ("rw6", "rw7"):
            raise ValueError(f"dialect must be 'rw6' or 'rw7', got {dialect!r}")
        self.dialect = dialect
        rws = dialect_for(6 if dialect == "rw6" else 7)
        self._scheme = rws.scheme
        self.user = rws.default_user if user is None else user
        password = rws.default_password if password is None else password
        self._host = host
        self._lock = threading.RLock()
        self._cond = threading.Condition(self._lock)
        self.faults = Faults(pendant)
        self.access = Access(self.faults)
        self.sessions = Sessions(dialect, self.user, password, max_sessions=max_sessions,
                                 idle_timeout_s=idle_timeout_s, on_end=self.access.session_ended)
        self.rapid = Rapid(self._cond, state_fn, move_fn, self.faults, task=task, module=module,
                           running=rapid_running)
        self.program = ProgramStore(self._lock, task, module)
        self.routes = routes_for(self)
        self.task, self.module = task, module
        self.started_at = ""
        self._requests = self._injected = 0
        self._front = HttpFront(host, port, tls=dialect == "rw7", answer=self._answer)
        self._loop: threading.Thread | None = None

    # --- lifetime --------------------------------------------------------------------
    def start(self) -> FakeController:
        """Bind, (RW7) make the certificate, and serve in background threads."""
        if self._front.started:
            return self
        self.started_at = time.strftime("%Y-%m-%d T %H:%M:%S", time.gmtime())
        self.rapid.stopping = False
        self._front.start()
        self._loop = threading.Thread(target=self.rapid.loop, name="fake-rws-rapid",
                                      daemon=True)
        self._loop.start()
        log.debug("fake %s controller at %s", self.dialect, self.url)
        return self

    def stop(self) -> None:
        """Stop serving, drop open connections, wait for a move in progress to end."""
        if not self._front.started:
            return
        self.rapid.shutdown()
        self._front.stop()
        if self._loop is not None:
            self._loop.join(timeout=10.0)

    def __enter__(self) -> FakeController:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def url(self) -> str:
        """`http://127.0.0.1:PORT` (rw6) or `https://127.0.0.1:PORT` (rw7)."""
        host = f"[{self._host}]" if ":" in self._host else self._host
        return f"{self._scheme}://{host}:{self._front.port()}"

    @property
    def ca_file(self) -> Path | None:
        """RW7: the PEM CA certificate that signed the server certificate (trust this)."""
        return self._front.ca_file

    # --- what tests and the virtual cell read and set ---------------------------------
    @property
    def stats(self) -> FakeStats:
        s = self.sessions
        return FakeStats(self._requests, s.challenges, s.logins, s.created, s.logouts,
                         s.expired, self._injected, self.rapid.moves, self.access.rmmp_requests)

    @property
    def max_sessions(self) -> int:
        return self.sessions.max_sessions

    @max_sessions.setter
    def max_sessions(self, value: int) -> None:
        self.sessions.max_sessions = int(value)

    @property
    def session_count(self) -> int:
        return self.sessions.count

    @property
    def files(self) -> dict[str, bytes]:
        return self.program.files

    def modules(self, task: str) -> list[str]:
        return self.program.modules(task)

    @property
    def pendant(self) -> Pendant:
        return self.faults.pendant

    @pendant.setter
    def pendant(self, pendant: Pendant) -> None:
        """What the FlexPendant's operator does with the next RMMP requests."""
        self.faults.pendant = pendant

    def inject_status(self, status: int, count: int = 1) -> None:
        """Answer the next `count` requests with HTTP `status` (before authentication)."""
        self.faults.inject_status(status, count)

    def fail_next_move(self, message: str = "simulated motion error") -> None:
        """Make the next move request end with sm_status = error and this sm_error."""
        self.faults.fail_next_move(message)

    def expire_sessions(self) -> None:
        """Forget all sessions and nonces: the next request is answered 401."""
        self.sessions.expire_all()

    def set_controller_state(self, state: str) -> None:
        with self._lock:
            self.rapid.ctrlstate = state

    def set_operation_mode(self, mode: str) -> None:
        """The key switch: leaving manual mode ends every RMMP privilege."""
        with self._lock:
            self.rapid.opmode = mode
            if mode not in MANUAL_MODES:
                self.access.drop_all_rmmp()

    def set_rapid_running(self, running: bool) -> None:
        self.rapid.set_running(running)

    @property
    def rapid_running(self) -> bool:
        with self._lock:
            return self.rapid.running

    @property
    def moving(self) -> bool:
        with self._lock:
            return self.rapid.moving

    def rapid_value(self, name: str, module: str | None = None, task: str | None = None) -> str:
        """Current RAPID text of a variable (StationMove's by default)."""
        return self.rapid.value((task or self.task, module or self.module, name))

    def set_rapid_value(self, name: str, value: str, dattyp: str = "num",
                        module: str | None = None, task: str | None = None) -> None:
        """Declare or set a RAPID variable as the controller's program would."""
        self.rapid.declare((task or self.task, module or self.module, name), value, dattyp)

    def wait_idle(self, timeout_s: float = 10.0) -> bool:
        """Wait until no move is in progress or pending; False on timeout."""
        return self.rapid.wait_idle(timeout_s)

    # --- one request -----------------------------------------------------------------
    def _answer(self, h: Handler) -> None:
        """Read, authenticate, check, route and answer one request."""
        length = int(h.headers.get("Content-Length") or 0)
        raw = h.rfile.read(length) if length else b""
        split = urlsplit(h.path)
        params = {k: v[-1] for k, v in parse_qs(split.query, keep_blank_values=True).items()}
        path = unquote(split.path)
        xhtml = self.dialect == "rw6" and params.get("json") != "1"
        with self._lock:
            self._requests += 1
        fault = self.faults.next_status()
        if fault is not None:
            with self._lock:
                self._injected += 1
            self._error(h, HttpError(fault, "injected fault", CODE_BUSY), xhtml)
            return
        cookies: list[str] = []
        try:
            session = self.sessions.authenticate(h.command, h.path, h.headers.get("Cookie", ""),
                                                 h.headers.get("Authorization"), cookies)
            if isinstance(session, Challenge):
                self._error(h, HttpError(401, "authentication required"), xhtml,
                            [("WWW-Authenticate", session.header)])
                return
            headers = {k.lower(): v for k, v in h.headers.items()}
            self.routes.check_headers(h.command, path, params, headers)
            form = {}
            if h.command == "POST":
                body = raw.decode("utf-8", "replace")
                form = {k: v[-1] for k, v in parse_qs(body, keep_blank_values=True).items()}
            status, reply = self.routes.route(FakeRequest(h.command, path, params, form, raw,
                                                          session))
        except HttpError as err:
            self._error(h, err, xhtml, [("Set-Cookie", c) for c in cookies])
            return
        except Exception as exc:  # a bug in the fake or in state_fn: a 500, not a hang
            log.exception("fake RWS failed on %s %s", h.command, path)
            self._error(h, HttpError(500, f"fake controller error: {exc}"), xhtml)
            return
        extra = [("Set-Cookie", c) for c in cookies]
        if reply is None:
            h.send(status, None, b"", extra)
        elif isinstance(reply, RawBody):
            h.send(status, reply.content_type, reply.data, extra)
        else:
            ctype, payload = render(self.dialect, self.url, reply, xhtml=xhtml)
            h.send(status, ctype, payload, extra)

    def _error(self, h: Handler, err: HttpError, xhtml: bool,
               extra: list[tuple[str, str]] | None = None) -> None:
        ctype, payload = render_error(self.dialect, err, xhtml=xhtml)
        h.send(err.status, ctype, payload, extra or [])

    def __repr__(self) -> str:
        state: Any = self.url if self._front.started else "stopped"
        return f"FakeController({self.dialect}, {state})"
