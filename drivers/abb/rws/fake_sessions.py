"""Authentication and sessions of the fake controller.

RWS 1.0 authenticates with HTTP Digest (RFC 7616, `digest.py`), RWS 2.0 with HTTP Basic
over TLS. The first authenticated request opens a session: the controller sets the
`-http-session-` and `ABBCX` cookies, and later requests ride on them (RWS 1.0 manual
3HAC050973, "Authentication and sessions"). A controller keeps a bounded number of
sessions (`max_sessions`, 70 here as on the station's controllers; beyond it, 503), and
forgets a session nobody used for `idle_timeout_s`: its cookie then gets a 401 and a
fresh challenge, and its slot is free for a new login. `/logout` ends a session at once.
"""

from __future__ import annotations

import base64
import hmac
import secrets
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from drivers.abb.rws.digest import REALM, DigestServer
from drivers.abb.rws.fake_wire import CODE_BUSY, HttpError

DEFAULT_MAX_SESSIONS = 70
DEFAULT_IDLE_TIMEOUT_S = 900.0  # the fake's default; set the cell's controller's own


@dataclass
class _Session:
    abbcx: str
    last_used: float


@dataclass(frozen=True)
class Challenge:
    """A 401 to send: the WWW-Authenticate header's value."""

    header: str


class Sessions:
    """Who may talk to the controller, and the sessions they hold."""

    def __init__(
        self,
        dialect: str,
        user: str,
        password: str,
        *,
        max_sessions: int = DEFAULT_MAX_SESSIONS,
        idle_timeout_s: float = DEFAULT_IDLE_TIMEOUT_S,
        on_end: Callable[[str], None] = lambda token: None,
        clock: Callable[[], float] = time.monotonic,
    ) -> None:
        self.dialect = dialect
        self.user = user
        self._password = password
        self.max_sessions = max_sessions
        self.idle_timeout_s = float(idle_timeout_s)
        self._on_end = on_end
        self._clock = clock
        self._lock = threading.RLock()
        self._digest = DigestServer({user: password}, realm=REALM)
        self._sessions: dict[str, _Session] = {}
        self.challenges = self.logins = self.created = self.logouts = self.expired = 0

    @property
    def count(self) -> int:
        with self._lock:
            self._expire_idle()
            return len(self._sessions)

    def authenticate(self, method: str, uri: str, cookie_header: str,
                     authorization: str | None, set_cookies: list[str]) -> str | Challenge:
        """The request's session token (a new session's cookies appended to
        `set_cookies`), or the Challenge to answer. HttpError 503 when the table is full."""
        token = _cookie(cookie_header, "-http-session-")
        with self._lock:
            self._expire_idle()
            if token is not None and token in self._sessions:
                self._sessions[token].last_used = self._clock()
                return token
        stale = False
        if self.dialect == "rw6":
            result = self._digest.verify(method, uri, authorization)
            ok, stale = result.ok, result.stale
        else:
            ok = self._basic_ok(authorization)
        if not ok:
            with self._lock:
                self.challenges += 1
            if self.dialect == "rw6":
                return Challenge(self._digest.challenge(stale=stale))
            return Challenge(f'Basic realm="{REALM}"')
        with self._lock:
            self.logins += 1
            if len(self._sessions) >= self.max_sessions:
                raise HttpError(503, f"too many sessions ({self.max_sessions}): log out one, "
                                "or wait until an idle one times out", CODE_BUSY)
            token = secrets.token_urlsafe(24)
            abbcx = str(secrets.randbelow(10**9))
            self._sessions[token] = _Session(abbcx, self._clock())
            self.created += 1
        secure = "; Secure" if self.dialect == "rw7" else ""
        set_cookies.append(f"-http-session-={token}; Path=/; HttpOnly{secure}")
        set_cookies.append(f"ABBCX={abbcx}; Path=/; HttpOnly{secure}")
        return token

    def logout(self, token: str) -> None:
        """End one session (GET /logout)."""
        with self._lock:
            if self._sessions.pop(token, None) is not None:
                self._on_end(token)
            self.logouts += 1

    def expire_all(self) -> None:
        """Forget every session and nonce: the next request is answered 401."""
        with self._lock:
            for token in list(self._sessions):
                del self._sessions[token]
                self._on_end(token)
            self._digest.forget_nonces()

    def _expire_idle(self) -> None:
        now = self._clock()
        for token, session in list(self._sessions.items()):
            if now - session.last_used > self.idle_timeout_s:
                del self._sessions[token]
                self.expired += 1
                self._on_end(token)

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


def _cookie(header: str, name: str) -> str | None:
    for part in header.split(";"):
        key, _, value = part.strip().partition("=")
        if key == name:
            return value
    return None
