"""Fake EGM controller: streams EgmRobot feedback datagrams over UDP at a fixed rate.

It speaks the controller's side of EGM position streaming and nothing else: every period it
asks `state_fn()` for the robot's state (a `drivers.abb.robot_state.RobotState` or
(joints_deg[6], cartesian_mm[3][, orient_quat[4]])), which the virtual cell supplies, and
sends one EgmRobot message to host:target_port, with the flange position and its unit
orientation quaternion (identity if the state gives none) as a controller sends them.
The schedule is drift-free (the next deadline is the previous one plus the period, not
"now plus the period"). With `sample_fn` each message is the state at its scheduled
instant, as a controller samples on its own cycle whenever the message then leaves: a
thread that runs late (a busy host) sends late, never off its grid. Loss is simulated on
the sending side with a seeded generator: a dropped message still consumes its sequence
number, so the listener sees the gap exactly as it would after real loss.

For manual runs (e.g. against `station read-joints --egm-port`) see `python -m drivers.abb.egm`
(__main__.py).
"""

from __future__ import annotations

import math
import random
import socket
import threading
import time
from collections import deque
from collections.abc import Callable, Sequence
from typing import Any

from drivers.abb.egm.codec import SEQ_MODULUS, encode_robot
from drivers.abb.robot_state import RobotState, as_state

StateFn = Callable[[], RobotState | Sequence[Any]]

_MAX_LAG_S = 1.0  # further behind schedule than this (process stalled): restart the schedule


def _check_probability(p: float) -> float:
    p = float(p)
    if not 0.0 <= p <= 1.0:
        raise ValueError(f"loss probability must be in [0, 1], got {p}")
    return p


class EgmStreamer:
    """Send EgmRobot feedback to UDP host:target_port from a thread, rate_hz times a second,
    each message stamped (feedBack.time) by `clock_fn`, the controller's clock."""

    def __init__(
        self,
        target_port: int,
        state_fn: StateFn,
        rate_hz: float = 250.0,
        host: str = "127.0.0.1",
        loss_probability: float = 0.0,
        seed: int = 0,
        *,
        start_seq: int = 0,
        clock_fn: Callable[[], float] = time.time,
        sample_fn: Callable[[float], tuple[float, RobotState | Sequence[Any]]] | None = None,
    ) -> None:
        if not (math.isfinite(rate_hz) and rate_hz > 0):
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        self.target = (host, int(target_port))
        self.rate_hz = float(rate_hz)
        self._state_fn = state_fn
        self._clock_fn = clock_fn  # the controller's clock (EgmClock), s since 1970
        # (controller clock, state) at a scheduled monotonic instant; None: clock_fn and
        # state_fn as each message is made
        self._sample_fn = sample_fn
        self._loss = _check_probability(loss_probability)
        self._rng = random.Random(seed)
        self._next_seq = start_seq % SEQ_MODULUS
        self._lock = threading.Lock()
        self._stopping = threading.Event()
        self._thread: threading.Thread | None = None
        self._sock: socket.socket | None = None
        self.sent = 0  # datagrams handed to the socket
        self.dropped = 0  # messages deliberately not sent (simulated loss)
        self.send_errors = 0  # sendto() failures (counted, streaming goes on)
        self.dropped_seqs: deque[int] = deque(maxlen=100_000)  # seqnos of the dropped messages
        self.last_sent_seq: int | None = None
        self.error: BaseException | None = None  # what stopped the thread, if state_fn raised

    def set_loss(self, p: float) -> None:
        """Change the simulated loss probability (0..1) while streaming."""
        p = _check_probability(p)
        with self._lock:
            self._loss = p

    @property
    def next_seq(self) -> int:
        """The sequence number the next message will carry."""
        return self._next_seq

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> EgmStreamer:
        if self._thread is not None:
            raise RuntimeError("EgmStreamer.start() called twice; make a new streamer")
        self._sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self._thread = threading.Thread(
            target=self._run, name=f"egm-streamer:{self.target[1]}", daemon=True
        )
        self._thread.start()
        return self

    def stop(self) -> None:
        """Stop sending (idempotent). The counters stay readable."""
        self._stopping.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(timeout=2.0)
        if self._sock is not None:
            self._sock.close()

    def __enter__(self) -> EgmStreamer:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        sock = self._sock
        assert sock is not None
        period_s = 1.0 / self.rate_hz
        t0_mono = time.monotonic()
        deadline = t0_mono
        while not self._stopping.is_set():
            seq = self._next_seq
            with self._lock:
                drop = self._rng.random() < self._loss  # one draw per message, dropped or not
            if drop:
                self.dropped += 1
                self.dropped_seqs.append(seq)
            else:
                try:
                    # the clock as the state is sampled (a controller stamps its sample, not
                    # the moment the message is done: the state's readout takes time)
                    if self._sample_fn is not None:
                        now_mono = deadline
                        clock_s, sampled = self._sample_fn(deadline)
                        state = as_state(sampled)
                    else:
                        now_mono, clock_s = time.monotonic(), self._clock_fn()
                        state = as_state(self._state_fn())
                    data = encode_robot(
                        seq,
                        state.joints_deg,
                        state.flange_mm,
                        tm_ms=int((now_mono - t0_mono) * 1000.0),
                        clock_s=clock_s,
                        orient_quat=state.orient_quat,
                    )
                except BaseException as exc:  # a broken state_fn ends streaming, visibly
                    self.error = exc
                    return
                try:
                    sock.sendto(data, self.target)
                except OSError:
                    self.send_errors += 1
                else:
                    self.sent += 1
                    self.last_sent_seq = seq
            self._next_seq = (seq + 1) % SEQ_MODULUS
            deadline += period_s
            delay = deadline - time.monotonic()
            if delay > 0:
                self._stopping.wait(delay)
            elif delay < -_MAX_LAG_S:
                deadline = time.monotonic()
