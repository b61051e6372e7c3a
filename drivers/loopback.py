"""Failures of the loopback fakes, kept by the address their clients open.

A fake runs in its client's process (tests, the virtual cell) on a real transport: a pty,
a loopback socket. When one fails inside (an exception in its event loop, say after a
dependency changed an API), its client sees only silence and would blame the wiring after
its retries. So a fake records its first failure here under the address its clients use
(`record_failure`) and stops answering; a client that gets no answer asks
`raise_if_failed(address)` before it reports a timeout, and raises `FakeFailed` naming the
fake's exception instead. A real device is never recorded, so real clients are unaffected.
"""

from __future__ import annotations

import logging
import threading

from drivers.errors import FakeFailed

log = logging.getLogger("drivers.loopback")

_lock = threading.Lock()
_failures: dict[str, str] = {}


def describe(exc: BaseException) -> str:
    """One line for an exception: its type and message."""
    text = str(exc).strip().splitlines()
    return f"{type(exc).__name__}: {text[0]}" if text and text[0] else type(exc).__name__


def record_failure(address: str, fake: str, exc: BaseException) -> bool:
    """Keep the first failure of the fake serving `address`; True if this is the first.

    fake: what failed, with the library it stands on ("fake indicator (pymodbus 3.16.3)"),
    so that the message names a dependency that changed under it."""
    line = f"{fake} failed inside: {describe(exc)}"
    with _lock:
        if address in _failures:
            return False
        _failures[address] = line
    log.debug("%s (%s)", line, address, exc_info=exc)  # the traceback, for debug logs only
    return True


def library_version(distribution: str) -> str:
    """'pymodbus 3.16.3': an installed distribution and its version, for messages."""
    from importlib.metadata import PackageNotFoundError, version  # only on a failure

    try:
        return f"{distribution} {version(distribution)}"
    except PackageNotFoundError:
        return distribution


def failure(address: str) -> str | None:
    """The recorded failure of the fake at `address`, or None."""
    with _lock:
        return _failures.get(address)


def clear(address: str) -> None:
    """Forget a failure (the fake at this address stopped; the address may be reused)."""
    with _lock:
        _failures.pop(address, None)


def raise_if_failed(address: str) -> None:
    """Raise `FakeFailed` if the fake serving `address` has failed."""
    line = failure(address)
    if line is not None:
        raise FakeFailed(f"{line} (the loopback fake at {address}; not a wiring or device "
                         "fault)")
