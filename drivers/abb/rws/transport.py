"""HTTP for RWS: authentication, the session cookie, 503 retries and error mapping.

One `Transport` is one RWS session on one httpx client. The controller hands out a
session cookie (`-http-session-`, `ABBCX`) after the first authenticated request; when it
forgets the session (timeout, controller restart) it answers 401 and the auth flow
authenticates again in the same call:

- RWS 1.0: HTTP Digest (httpx.DigestAuth, RFC 7616), which answers each 401 challenge
  with a fresh nonce.
- RWS 2.0: HTTP Basic, sent on the first request and after a 401 only, so a live session
  rides on its cookie and the controller's session pool is not exhausted.

HTTP 503 (controller busy, too many sessions) is retried with a doubling delay. Any
other 4xx/5xx becomes an `RwsHttpError` with the controller's return code and message.
Credentials never reach a log line or an exception message.
"""

from __future__ import annotations

import base64
import json
import logging
import ssl
import threading
import time
from collections.abc import Generator
from pathlib import Path
from typing import Any
from urllib.parse import urlencode

import httpx

from drivers.abb.rws.dialect import Dialect, Request
from drivers.abb.rws.errors import (
    RwsAuthError,
    RwsConnectionError,
    RwsHttpError,
    RwsTimeout,
    RwsTlsError,
    RwsUnavailable,
    RwsUsageError,
)
from drivers.errors import ProtocolError

log = logging.getLogger("drivers.abb.rws")

VerifyTls = bool | str | Path


class _SessionBasicAuth(httpx.Auth):
    """Basic credentials when there is no session cookie yet, and again after a 401."""

    def __init__(self, user: str, password: str) -> None:
        token = base64.b64encode(f"{user}:{password}".encode()).decode("ascii")
        self._header = f"Basic {token}"

    def __repr__(self) -> str:
        return "<SessionBasicAuth>"

    def auth_flow(self, request: httpx.Request) -> Generator[httpx.Request, httpx.Response, None]:
        sent = "-http-session-" not in request.headers.get("cookie", "")
        if sent:
            request.headers["Authorization"] = self._header
        response = yield request
        if response.status_code == 401 and not sent:
            log.info("RWS answered 401 (session expired or unknown): authenticating again")
            request.headers["Authorization"] = self._header
            yield request


class _LoggingDigestAuth(httpx.DigestAuth):
    """httpx's Digest auth, logging (without secrets) when the controller challenges."""

    def __repr__(self) -> str:
        return "<DigestAuth>"

    def auth_flow(self, request: httpx.Request) -> Generator[httpx.Request, httpx.Response, None]:
        flow = super().auth_flow(request)
        outgoing = next(flow)
        while True:
            response = yield outgoing
            if response.status_code == 401:
                log.info("RWS answered 401 (session expired or none yet): digest authentication")
            try:
                outgoing = flow.send(response)
            except StopIteration:
                return


def tls_verify_setting(verify_tls: VerifyTls) -> bool | ssl.SSLContext:
    """httpx `verify=`: True (system trust), False (no checks), or a context trusting a file."""
    if verify_tls is True or verify_tls is False:
        return verify_tls
    path = Path(verify_tls)
    if not path.is_file():
        raise RwsUsageError(f"TLS CA/certificate file {path} does not exist")
    try:
        return ssl.create_default_context(cafile=str(path))
    except ssl.SSLError as exc:
        raise RwsUsageError(f"TLS CA/certificate file {path} is not PEM: {exc}") from None


class Transport:
    """One authenticated RWS session; `call()` sends a dialect `Request` and returns JSON."""

    def __init__(
        self,
        base_url: str,
        dialect: Dialect,
        user: str,
        password: str,
        verify_tls: VerifyTls = True,
        timeout_s: float = 5.0,
        retries_503: int = 3,
        retry_delay_s: float = 0.2,
    ) -> None:
        self.base_url = base_url
        self.dialect = dialect
        self.timeout_s = float(timeout_s)
        self.retries_503 = max(0, int(retries_503))
        self.retry_delay_s = max(0.0, float(retry_delay_s))
        self._verify_tls = verify_tls
        auth: httpx.Auth
        if dialect.auth == "digest":
            auth = _LoggingDigestAuth(user, password)
        else:
            auth = _SessionBasicAuth(user, password)
        self._lock = threading.Lock()
        self._http = httpx.Client(
            base_url=base_url,
            auth=auth,
            headers=dialect.headers(),
            verify=tls_verify_setting(verify_tls),
            timeout=httpx.Timeout(self.timeout_s),
            trust_env=False,
            follow_redirects=False,
        )

    def close(self) -> None:
        self._http.close()

    def call(self, req: Request) -> Any:
        """Send `req`; the parsed JSON body, or None for an empty (204) reply."""
        params = self.dialect.query(req.params)
        headers: dict[str, str] = {}
        content: bytes | None = None
        if req.form is not None:
            headers["Content-Type"] = self.dialect.form_content_type()
            content = urlencode(req.form).encode("ascii")
        elif req.body is not None:
            headers["Content-Type"] = self.dialect.file_content_type()
            content = req.body
        attempts = self.retries_503 + 1
        for attempt in range(1, attempts + 1):
            started = time.perf_counter()
            response = self._send(req, params, headers, content)
            elapsed_ms = (time.perf_counter() - started) * 1e3
            log.debug(
                "RWS %s %s -> %d (%.1f ms)", req.method, req.path, response.status_code, elapsed_ms
            )
            if response.status_code == 503 and attempt < attempts:
                delay = self.retry_delay_s * 2 ** (attempt - 1)
                log.info(
                    "RWS %s %s: 503 Service Unavailable, retry %d/%d in %.2f s",
                    req.method, req.path, attempt, self.retries_503, delay,
                )
                time.sleep(delay)
                continue
            return self._result(req, response, attempt)
        raise AssertionError("unreachable")  # pragma: no cover

    # --- internals -------------------------------------------------------------------
    def _send(
        self, req: Request, params: dict[str, str], headers: dict[str, str], content: bytes | None
    ) -> httpx.Response:
        where = f"RWS at {self.base_url}"
        try:
            with self._lock:
                return self._http.request(
                    req.method, req.path, params=params, headers=headers, content=content
                )
        except httpx.ConnectTimeout:
            raise RwsConnectionError(
                f"cannot reach {where}: no connection within {self.timeout_s:g} s"
            ) from None
        except httpx.TimeoutException:
            raise RwsTimeout(
                f"{where} did not answer {req.method} {req.path} within {self.timeout_s:g} s"
            ) from None
        except httpx.ConnectError as exc:
            raise self._connect_error(exc) from None
        except httpx.RemoteProtocolError as exc:
            raise RwsConnectionError(
                f"{where} did not answer with valid HTTP ({_one_line(exc)}); "
                f"check the URL scheme (RobotWare 6 is http://, RobotWare 7 https://)"
            ) from None
        except httpx.HTTPError as exc:
            hint = ""
            if isinstance(exc, httpx.ReadError) and self.base_url.startswith("http://"):
                hint = " (an https:// controller, RobotWare 7, drops plain HTTP like this)"
            raise RwsConnectionError(f"cannot talk to {where}: {_one_line(exc)}{hint}") from None

    def _connect_error(self, exc: httpx.ConnectError) -> Exception:
        where = f"RWS at {self.base_url}"
        cause = _ssl_cause(exc)
        if isinstance(cause, ssl.SSLCertVerificationError):
            reason = cause.verify_message or _one_line(cause)
            hint = (
                "pass the controller's CA/certificate file, or turn verification off "
                "(--insecure / verify_tls=False) for a controller with a self-signed certificate"
            )
            if not isinstance(self._verify_tls, bool):
                hint = f"the certificate does not match the trusted file {self._verify_tls}"
            return RwsTlsError(f"TLS certificate of {where} not trusted ({reason}); {hint}")
        if isinstance(cause, ssl.SSLError):
            return RwsConnectionError(
                f"TLS handshake with {where} failed ({_one_line(cause)}); "
                f"check the URL scheme (RobotWare 6 is http://, RobotWare 7 https://)"
            )
        return RwsConnectionError(f"cannot reach {where}: {_one_line(exc)}")

    def _result(self, req: Request, response: httpx.Response, attempts: int) -> Any:
        status = response.status_code
        what = f"RWS at {self.base_url}: {req.method} {req.path}"
        if 200 <= status < 300:
            if status == 204 or not response.content:
                return None
            try:
                return response.json()
            except (json.JSONDecodeError, UnicodeDecodeError):
                raise ProtocolError(f"{what} answered {status}, body not JSON") from None
        code, detail = self.dialect.error(_json_or_none(response))
        suffix = ""
        if detail or code is not None:
            suffix = ": " + detail + (f" (code {code})" if code is not None else "")
        if status == 401:
            offered = response.headers.get("www-authenticate", "").split(" ", 1)[0].lower()
            if offered in ("basic", "digest") and offered != self.dialect.auth:
                other = "RWS 2.0 (RobotWare 7)" if offered == "basic" else "RWS 1.0 (RobotWare 6)"
                raise RwsAuthError(
                    f"RWS at {self.base_url} asks for {offered.capitalize()} authentication, "
                    f"so it speaks {other}, not RobotWare {self.dialect.rw}; check --rw"
                )
            raise RwsAuthError(
                f"RWS at {self.base_url} rejected the credentials (HTTP 401); "
                f"check the user and password"
            )
        if status == 503:
            raise RwsUnavailable(
                f"{what} answered 503 Service Unavailable {attempts} time(s) "
                f"(controller busy or out of sessions){suffix}",
                status, code, detail,
            )
        reason = response.reason_phrase or "error"
        raise RwsHttpError(f"{what} failed: HTTP {status} {reason}{suffix}", status, code, detail)


def _json_or_none(response: httpx.Response) -> Any:
    try:
        return response.json()
    except (json.JSONDecodeError, UnicodeDecodeError):
        return None


def _ssl_cause(exc: BaseException) -> ssl.SSLError | None:
    seen: set[int] = set()
    current: BaseException | None = exc
    while current is not None and id(current) not in seen:
        if isinstance(current, ssl.SSLError):
            return current
        seen.add(id(current))
        current = current.__cause__ or current.__context__
    return None


def _one_line(exc: BaseException) -> str:
    text = " ".join(str(exc).split())
    return text or type(exc).__name__
