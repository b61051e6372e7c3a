"""The fake controller's HTTP server: plain HTTP (RobotWare 6) or HTTPS with a throwaway
CA and certificate (RobotWare 7, `drivers.abb.tls`), HTTP/1.1 keep-alive, one thread per
connection. It hands every request to `answer(handler)` and closes open connections on
stop.
"""

from __future__ import annotations

import contextlib
import logging
import socket
import ssl
import tempfile
import threading
from collections.abc import Callable
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer
from pathlib import Path
from typing import Any

from drivers.abb.tls import TlsFiles, make_tls_files, server_context

log = logging.getLogger("drivers.abb.rws.fake")

Answer = Callable[["Handler"], None]


class HttpFront:
    """Binds, serves in a background thread, and stops; `tls` for RobotWare 7."""

    def __init__(self, host: str, port: int, *, tls: bool, answer: Answer) -> None:
        self._host, self._port, self._tls_wanted = host, port, tls
        self._answer = answer
        self._server: _Server | None = None
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()
        self._conns: set[socket.socket] = set()
        self._tmp: tempfile.TemporaryDirectory[str] | None = None
        self._tls: TlsFiles | None = None
        self.tls_context: ssl.SSLContext | None = None

    @property
    def started(self) -> bool:
        return self._server is not None

    def start(self) -> None:
        if self._tls_wanted:
            self._tmp = tempfile.TemporaryDirectory(prefix="fake-rws-tls-")
            self._tls = make_tls_files(self._tmp.name, hosts=_cert_hosts(self._host))
            self.tls_context = server_context(self._tls)
        handler = type("BoundHandler", (Handler,), {"front": self})
        self._server = _Server((self._host, self._port), handler)
        self._thread = threading.Thread(target=self._server.serve_forever, args=(0.05,),
                                        name="fake-rws-http", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        if self._server is None:
            return
        self._server.shutdown()
        with self._lock:
            conns = list(self._conns)
        for conn in conns:
            with contextlib.suppress(OSError):
                conn.shutdown(socket.SHUT_RDWR)
        self._server.server_close()
        if self._thread is not None:
            self._thread.join(timeout=10.0)
        self._server = None
        if self._tmp is not None:
            self._tmp.cleanup()
            self._tmp = None

    def port(self) -> int:
        if self._server is None:
            raise RuntimeError("fake controller not started")
        return int(self._server.server_address[1])

    @property
    def ca_file(self) -> Path | None:
        return self._tls.ca_cert if self._tls else None

    def answer(self, handler: Handler) -> None:
        self._answer(handler)

    def track(self, raw: socket.socket) -> None:
        with self._lock:
            self._conns.add(raw)

    def forget(self, raw: socket.socket) -> None:
        with self._lock:
            self._conns.discard(raw)


class _Server(ThreadingHTTPServer):
    daemon_threads = True
    allow_reuse_address = True

    def handle_error(self, request: Any, client_address: Any) -> None:
        log.debug("fake RWS connection from %s ended with an error", client_address, exc_info=True)


class Handler(BaseHTTPRequestHandler):
    """One connection; every method goes to the front's `answer`."""

    protocol_version = "HTTP/1.1"
    server_version = "FakeRWS/1.0"
    timeout = 30.0  # close idle keep-alive connections
    front: HttpFront

    def setup(self) -> None:
        raw = self._raw = self.request
        self.front.track(raw)
        try:
            raw.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)  # no Nagle stalls
            tls = self.front.tls_context
            if tls is not None:
                raw.settimeout(self.timeout)
                self.request = tls.wrap_socket(raw, server_side=True)
            super().setup()
        except BaseException:  # e.g. the client rejected our certificate
            self.front.forget(raw)
            raise

    def finish(self) -> None:
        try:
            super().finish()
        finally:
            self.front.forget(self._raw)

    def do_GET(self) -> None:
        self.front.answer(self)

    def do_POST(self) -> None:
        self.front.answer(self)

    def do_PUT(self) -> None:
        self.front.answer(self)

    def do_DELETE(self) -> None:
        self.front.answer(self)

    def send(self, status: int, content_type: str | None, payload: bytes,
             headers: list[tuple[str, str]]) -> None:
        """Write one complete reply."""
        self.send_response(status)
        if payload and content_type:
            self.send_header("Content-Type", content_type)
        self.send_header("Content-Length", str(len(payload)))
        for name, value in headers:
            self.send_header(name, value)
        self.end_headers()
        if payload:
            self.wfile.write(payload)

    def log_message(self, format: str, *args: Any) -> None:
        log.debug("fake RWS %s: " + format, self.address_string(), *args)


def _cert_hosts(host: str) -> tuple[str, ...]:
    hosts = [host, "127.0.0.1", "localhost"]
    return tuple(dict.fromkeys(hosts))
