"""`RwsClient`: one small interface to an ABB controller over RWS 1.0 (RW6) or 2.0 (RW7).

It reads what the station needs (joint angles in deg, the flange position in the base
frame in mm, controller state, operating mode, RAPID execution state), reads and writes
RAPID data as RAPID text, and starts and stops RAPID. The dialect (`dialect.py`) knows
the paths and payload shapes; the transport (`transport.py`) knows authentication,
sessions, retries and errors. `connect()` opens a session and checks it with one request.
"""

from __future__ import annotations

import logging
import time
from typing import Any

import httpx

from drivers.abb.rws.dialect import Dialect, Request, dialect_for
from drivers.abb.rws.errors import RwsAccessRefused, RwsUsageError
from drivers.abb.rws.transport import Transport, VerifyTls
from drivers.errors import ProtocolError

log = logging.getLogger("drivers.abb.rws")

DEFAULT_TIMEOUT_S = 5.0
RMMP_WAIT_S = 60.0  # how long the operator has to accept RMMP on the FlexPendant
RMMP_POLL_S = 0.25  # polls keep the request alive (the controller drops it after 10 s)


def default_credentials(rw: int) -> tuple[str, str]:
    """The factory user and password of RobotWare `rw`: RW6 "Default User", RW7 "Admin"."""
    dialect = dialect_for(rw)
    return dialect.default_user, dialect.default_password


def infer_rw(url: str) -> int:
    """RobotWare version implied by the URL scheme: https -> 7, http -> 6."""
    return 7 if url.strip().lower().startswith("https://") else 6


class RwsClient:
    """A session with one controller; use `connect()` to make one. Thread-safe."""

    def __init__(
        self,
        url: str,
        rw: int | None = None,
        user: str | None = None,
        password: str | None = None,
        verify_tls: VerifyTls = True,
        timeout_s: float = DEFAULT_TIMEOUT_S,
        retries_503: int = 3,
        retry_delay_s: float = 0.2,
    ) -> None:
        base_url = _check_url(url)
        self._dialect: Dialect = dialect_for(infer_rw(base_url) if rw is None else rw)
        self.url = base_url
        self._transport = Transport(
            base_url,
            self._dialect,
            self._dialect.default_user if user is None else user,
            self._dialect.default_password if password is None else password,
            verify_tls=verify_tls,
            timeout_s=timeout_s,
            retries_503=retries_503,
            retry_delay_s=retry_delay_s,
        )
        self._closed = False

    def __repr__(self) -> str:
        return f"RwsClient(url={self.url!r}, rw={self.rw})"

    @property
    def rw(self) -> int:
        """RobotWare major version of this session's dialect (6 or 7)."""
        return self._dialect.rw

    # --- reads -----------------------------------------------------------------------
    def joints_deg(self) -> tuple[float, ...]:
        """The six robot joint angles, deg (the mechanical unit's current jointtarget)."""
        state = self._state(self._dialect.jointtarget(), "ms-jointtarget")
        return tuple(_float(state, f"rax_{i}") for i in range(1, 7))

    def cartesian_mm(self) -> tuple[float, float, float]:
        """The flange (tool0) position in the base frame, mm (robtarget, coordinate=Base)."""
        state = self._state(self._dialect.robtarget(), "ms-robtargets")
        return (_float(state, "x"), _float(state, "y"), _float(state, "z"))

    def controller_state(self) -> str:
        """`motoron`, `motoroff`, `guardstop`, `emergencystop`, `sysfail`, `init`, ..."""
        return _text(self._state(self._dialect.ctrlstate()), "ctrlstate")

    def operation_mode(self) -> str:
        """`AUTO`, `MANR` (manual reduced speed), `MANF` (manual full speed), ..."""
        return _text(self._state(self._dialect.opmode()), "opmode")

    def rapid_running(self) -> bool:
        """True while RAPID executes (ctrlexecstate `running`)."""
        return _text(self._state(self._dialect.execution()), "ctrlexecstate") == "running"

    def read_rapid(self, task: str, module: str, name: str) -> str:
        """The value of RAPID data `task/module/name` as RAPID text (`3`, `"ok"`, `[[..]]`)."""
        return _text(self._state(self._dialect.read_symbol(task, module, name)), "value")

    # --- writes ----------------------------------------------------------------------
    def write_rapid(self, task: str, module: str, name: str, value: str) -> None:
        """Set RAPID data `task/module/name` to `value` (RAPID text). RW7 takes mastership."""
        if not isinstance(value, str):
            raise RwsUsageError(f"RAPID value must be RAPID text (str), got {type(value).__name__}")
        self._transport.call(self._dialect.write_symbol(task, module, name, value))
        log.debug("RAPID %s/%s/%s := %s", task, module, name, value)

    def start_rapid(self) -> None:
        """Start RAPID execution (continue from the program pointer, cycle forever)."""
        self._transport.call(self._dialect.start())

    def stop_rapid(self) -> None:
        """Stop RAPID execution."""
        self._transport.call(self._dialect.stop())

    # --- the program ------------------------------------------------------------------
    def upload_file(self, remote_path: str, data: bytes) -> None:
        """Write `data` to the controller's file `remote_path` (e.g. `$HOME/X.mod`)."""
        self._transport.call(self._dialect.upload(remote_path, data))
        log.debug("RWS uploaded %d bytes to %s", len(data), remote_path)

    def load_module(self, remote_path: str, task: str = "T_ROB1", *, replace: bool = True
                    ) -> None:
        """Load the RAPID module file `remote_path` into `task` (replacing a module of the
        same name). RW6 takes edit mastership for it, RW7 implicitly; in manual mode the
        controller wants RMMP first (`request_rmmp`)."""
        if self._dialect.rw == 6:
            self._transport.call(self._dialect.mastership("request"))
            try:
                self._transport.call(self._dialect.load_module(task, remote_path, replace))
            finally:
                self._transport.call(self._dialect.mastership("release"))
        else:
            self._transport.call(self._dialect.load_module(task, remote_path, replace))
        log.info("RWS loaded %s into %s", remote_path, task)

    # --- manual mode ------------------------------------------------------------------
    def request_rmmp(self, timeout_s: float = RMMP_WAIT_S, poll_s: float = RMMP_POLL_S,
                     privilege: str = "modify") -> None:
        """Ask for write access in manual mode (RMMP) and wait, polling, until the
        FlexPendant's operator grants it. RwsAccessRefused when the operator denies it,
        the request lapses, or nobody answers within `timeout_s` (then it is cancelled).

        RWS 1.0 manual 3HAC050973, "Operations on RMMP": the request is answered 202, the
        pendant must accept it, and "Poll for RMMP grant status" keeps it alive."""
        self._transport.call(self._dialect.rmmp_request(privilege))
        deadline = time.monotonic() + timeout_s
        log.info("RWS %s: RMMP requested; waiting for the FlexPendant", self.url)
        while True:
            status = _text(self._state(self._dialect.rmmp_poll(), "user-rmmp-poll"), "status")
            if status == "GRANTED":
                log.info("RWS %s: RMMP granted", self.url)
                return
            if status != "PENDING":
                why = ("the FlexPendant operator denied it" if status == "DENIED" else
                       f"the controller dropped the request ({status})")
                raise RwsAccessRefused(f"RWS at {self.url}: no write access in manual mode "
                                       f"(RMMP): {why}")
            if time.monotonic() >= deadline:
                self.cancel_rmmp()
                raise RwsAccessRefused(
                    f"RWS at {self.url}: no write access in manual mode (RMMP): nobody "
                    f"accepted the request on the FlexPendant within {timeout_s:g} s")
            time.sleep(poll_s)

    def cancel_rmmp(self) -> None:
        """Give back RMMP (held or requested); best effort, never raises."""
        try:
            self._transport.call(self._dialect.rmmp_cancel())
        except Exception as exc:  # the privilege ends with the session or mode anyway
            log.debug("RWS RMMP cancel failed: %s", exc)

    def modules(self, task: str = "T_ROB1") -> list[str]:
        """The names of the modules loaded in `task`."""
        doc = self._transport.call(self._dialect.modules(task))
        try:
            states = self._dialect.states(doc)
        except (KeyError, TypeError, IndexError):
            raise ProtocolError(f"RWS at {self.url}: unexpected reply listing the modules of "
                                f"{task}") from None
        return [str(s.get("name", "")) for s in states if isinstance(s, dict) and s.get("name")]

    # --- lifetime --------------------------------------------------------------------
    def close(self, *, logout: bool = True) -> None:
        """Log out (frees the controller's session slot) and close the connection;
        logout False: only close (a controller that never answered)."""
        if self._closed:
            return
        self._closed = True
        try:
            if logout:
                self._transport.call(self._dialect.logout())
        except Exception as exc:  # best effort: the session times out on its own
            log.debug("RWS logout failed: %s", exc)
        finally:
            self._transport.close()

    def __enter__(self) -> RwsClient:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # --- internals -------------------------------------------------------------------
    def _state(self, req: Request, type_: str | None = None) -> dict[str, Any]:
        doc = self._transport.call(req)
        try:
            states = self._dialect.states(doc)
        except (KeyError, TypeError, IndexError):
            raise ProtocolError(
                f"RWS at {self.url}: unexpected reply to GET {req.path} "
                f"(no resource list for RWS {self._dialect.name})"
            ) from None
        for state in states:
            if isinstance(state, dict) and (type_ is None or state.get("_type") == type_):
                return state
        want = f" of type {type_}" if type_ else ""
        raise ProtocolError(f"RWS at {self.url}: reply to GET {req.path} has no resource{want}")


def connect(
    url: str,
    rw: int | None = None,
    user: str | None = None,
    password: str | None = None,
    verify_tls: VerifyTls = True,
    timeout_s: float = DEFAULT_TIMEOUT_S,
    retries_503: int = 3,
    retry_delay_s: float = 0.2,
) -> RwsClient:
    """Open an RWS session and check it (reads the controller state once).

    rw: 6 (RWS 1.0, Digest) or 7 (RWS 2.0, HTTPS + Basic); None infers it from the URL
    scheme. user/password None: the RobotWare default user. verify_tls: True (system
    trust store), False (accept any certificate, for self-signed controllers), or the
    path of a PEM CA/certificate file to trust.
    """
    client = RwsClient(
        url, rw, user, password, verify_tls, timeout_s, retries_503, retry_delay_s
    )
    try:
        state = client.controller_state()
    except BaseException:
        client.close(logout=False)
        raise
    log.info("RWS session with %s (RobotWare %d), controller %s", client.url, client.rw, state)
    return client


def _check_url(url: str) -> str:
    try:
        parsed = httpx.URL(url.strip())
    except (httpx.InvalidURL, TypeError):
        raise RwsUsageError("RWS URL is not a valid URL (want http://HOST[:PORT])") from None
    if parsed.scheme not in ("http", "https") or not parsed.host:
        raise RwsUsageError(
            f"RWS URL must be http://HOST[:PORT] or https://HOST[:PORT], got scheme "
            f"{parsed.scheme or 'none'!r}"
        )
    if parsed.userinfo:
        raise RwsUsageError("RWS URL must not contain a user or password; pass them separately")
    if parsed.path not in ("", "/") or parsed.query:
        raise RwsUsageError(f"RWS URL must be the controller root, not a path ({parsed.path!r})")
    port = f":{parsed.port}" if parsed.port else ""
    host = f"[{parsed.host}]" if ":" in parsed.host else parsed.host
    return f"{parsed.scheme}://{host}{port}"


def _text(state: dict[str, Any], key: str) -> str:
    if key not in state:
        raise ProtocolError(f"RWS reply {state.get('_type', 'resource')!r} has no field {key!r}")
    return str(state[key])


def _float(state: dict[str, Any], key: str) -> float:
    text = _text(state, key)
    try:
        return float(text)
    except ValueError:
        raise ProtocolError(f"RWS field {key!r} is not a number: {text!r}") from None


__all__ = ["RwsClient", "connect", "default_credentials", "infer_rw"]
