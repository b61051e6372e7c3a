"""The fake indicator's RS485 line in a process of its own: each request's arrival stamped,
each reply written at the instant its device would have finished sending it.

    python -I drivers/indicator/line.py PTY_FD SOCKET_FD    # started by `FakeIndicator`

A real device's line is hardware: a request arrives at the device a fixed wire time after
the station wrote it, and the device's reply ends on the line when its turnaround and
its bytes take it there. A fake that shares an interpreter with the virtual cell (its
controller, its EGM stream, its truth) wakes to a request only when that interpreter
lets it, milliseconds late under load, and the cell's sampling instant, its reply and
the station's stamps then part by that much. This process does nothing else, so it
wakes as soon as the kernel lets it:

  - it holds the client's end of the pty (the master) and, for every chunk of bytes
    that arrives, sends the fake `b"R" + arrival (monotonic s, <d) + bytes` over a
    SOCK_SEQPACKET socket (message boundaries kept);
  - once it runs, it sends `b"U"` (up): the fake starts only then, so that no request
    waits in the pty for this process to start and is stamped late;
  - the fake answers `b"W" + not_before (<d) + frame`: the reply, written to the pty at
    `not_before` (a precise timeout of select(2), not the event loop's millisecond
    epoll), or at once when that instant has passed; replies go out in order.

CLOCK_MONOTONIC is the machine's, so the stamps mean the same in every process. Only
the standard library is imported (it starts in tens of milliseconds). It ends when the
socket closes: the fake stopped, or its process died.
"""

from __future__ import annotations

import contextlib
import os
import select
import signal
import socket
import struct
import sys
import time
from collections import deque

STAMP = struct.Struct("<d")
ARRIVED = b"R"
WRITE = b"W"
UP = b"U"
MAX_MESSAGE = 65536


def serve(pty_fd: int, sock: socket.socket) -> int:
    """Relay between the pty and the fake (module docstring) until the socket closes."""
    os.set_blocking(pty_fd, False)
    sock.send(UP)
    due: deque[tuple[float, bytes]] = deque()
    watched = [pty_fd, sock.fileno()]
    while True:
        timeout = None if not due else max(due[0][0] - time.monotonic(), 0.0)
        readable, _, _ = select.select(watched, [], [], timeout)
        now = time.monotonic()
        if pty_fd in readable:
            try:
                data = os.read(pty_fd, MAX_MESSAGE - 16)
            except (BlockingIOError, InterruptedError):
                data = b""
            except OSError:  # the client's side is gone for now (EIO): wait for it
                data = b""
                time.sleep(0.001)
            if data:
                sock.send(ARRIVED + STAMP.pack(now) + data)
        if sock.fileno() in readable:
            message = sock.recv(MAX_MESSAGE)
            if not message:
                return 0
            if message[:1] == WRITE:
                (not_before,) = STAMP.unpack_from(message, 1)
                due.append((not_before, message[1 + STAMP.size:]))
        while due and due[0][0] <= time.monotonic():
            _, frame = due.popleft()
            with contextlib.suppress(OSError):  # a full or closed pty loses it, as a line would
                os.write(pty_fd, frame)


def _prefer_the_line() -> str:
    """Ask the kernel to run this process first when it wakes, as hardware would not wait:
    the lowest real-time priority (SCHED_FIFO 1) where allowed, else a raised nice; what
    it got, for the fake's log. It sleeps in select(2) between two short steps a read,
    so it takes no time from the others."""
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(1))
        return "SCHED_FIFO 1"
    except (AttributeError, OSError):
        pass
    try:
        os.setpriority(os.PRIO_PROCESS, 0, -10)
        return "nice -10"
    except (AttributeError, OSError):
        return "normal"


def main(argv: list[str]) -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a terminal's Ctrl-C is the station's
    _prefer_the_line()
    pty_fd, sock_fd = int(argv[1]), int(argv[2])
    sock = socket.socket(fileno=sock_fd)
    try:
        return serve(pty_fd, sock)
    except OSError:  # the fake's end went away mid-message
        return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv))
