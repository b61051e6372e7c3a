r"""The virtual robot's motion: timed joint moves and the vibration that follows each one.

With a `MotionProfile` (the robot file's [motion] axis limits at the cell's speed
fraction, as `station --sim` sets up) a move from q_a to q_b takes the synchronised
trapezoid's time and follows its profile s(u), exactly as the planner estimates it
(`station.plan.motion`). Without one, a move takes T = max(T_min, max_i |q_b,i - q_a,i|
/ v) seconds (all axes arrive together) along a quintic smoothstep s(u) = 10u^3 - 15u^4
+ 6u^5, u = t/T. After arrival the arm rings down: for t' = t - t_arrival,

    q(t') = q_b + a cos(2 pi f t') exp(-t' / tau),
    a = A (q_b - q_a) / |dq|_inf * min(1, |dq|_inf / 10 deg),   dq = q_b - q_a

so a long move leaves an oscillation of amplitude A along its direction and a
short move a smaller one. Every duration (T_min, T, tau, 1/f) is multiplied by
`time_scale`, so a test can run the whole cell 100 times faster than life.

The state is a pure function of time and the move log, so a test can ask afterwards where
the robot truly was at any instant (`joints_at`), and whether it was still moving.
"""

from __future__ import annotations

import math
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from station.plan.motion import MotionProfile, progress

FULL_VIBRATION_MOVE_DEG = 10.0


@dataclass(frozen=True)
class MotionSettings:
    """How the virtual robot moves (durations at time_scale 1, i.e. real seconds)."""

    speed_deg_s: float = 60.0  # the fastest axis's speed (without a profile)
    min_duration_s: float = 0.3  # shortest move (acceleration and deceleration; ditto)
    vibration_deg: float = 0.03  # ring-down amplitude after a long move, deg
    vibration_hz: float = 6.0
    vibration_tau_s: float = 0.2
    time_scale: float = 1.0
    profile: MotionProfile | None = None  # per-axis trapezoids (station.plan.motion)

    def __post_init__(self) -> None:
        for name in ("speed_deg_s", "time_scale", "vibration_hz", "vibration_tau_s"):
            if not getattr(self, name) > 0:
                raise ValueError(f"motion {name} must be > 0, got {getattr(self, name)!r}")


@dataclass(frozen=True)
class Move:
    """One move in the motion log. Times are time.monotonic() seconds; *_wall are epoch."""

    index: int
    start_s: float
    end_s: float
    from_deg: np.ndarray
    to_deg: np.ndarray
    amplitude_deg: np.ndarray  # ring-down amplitude per axis at arrival
    wall_offset_s: float  # epoch = monotonic + wall_offset_s
    acceleration_fraction: float = 0.0  # r of the trapezoid; 0: the quintic smoothstep

    @property
    def start_wall_s(self) -> float:
        return self.start_s + self.wall_offset_s

    @property
    def end_wall_s(self) -> float:
        return self.end_s + self.wall_offset_s

    def settled_s(self, tau_s: float, threshold_deg: float) -> float:
        """Monotonic time after which the ring-down stays below `threshold_deg` on every axis."""
        peak = float(np.max(np.abs(self.amplitude_deg)))
        if peak <= threshold_deg:
            return self.end_s
        return self.end_s + tau_s * math.log(peak / threshold_deg)


def smoothstep(u: np.ndarray | float) -> np.ndarray | float:
    """Quintic 0 -> 1 with zero speed and acceleration at both ends."""
    u = np.clip(u, 0.0, 1.0)
    return u**3 * (10.0 + u * (-15.0 + 6.0 * u))


class Motion:
    """The robot's true joint angles as a function of time; thread-safe."""

    def __init__(self, home_deg: Sequence[float], settings: MotionSettings | None = None) -> None:
        self.settings = settings or MotionSettings()
        self._home = np.asarray(home_deg, float).copy()
        self._moves: list[Move] = []
        self._lock = threading.Lock()
        self._abort = threading.Event()
        self.wall_offset_s = time.time() - time.monotonic()

    # -- derived durations ---------------------------------------------------------------
    @property
    def tau_s(self) -> float:
        return self.settings.vibration_tau_s * self.settings.time_scale

    @property
    def omega(self) -> float:
        return 2.0 * math.pi * self.settings.vibration_hz / self.settings.time_scale

    def duration_s(self, from_deg: np.ndarray, to_deg: np.ndarray) -> float:
        s = self.settings
        travel = float(np.max(np.abs(to_deg - from_deg)))
        if travel == 0.0:
            return 0.0
        if s.profile is not None:
            return float(s.profile.move_time_s(from_deg, to_deg)) * s.time_scale
        return max(s.min_duration_s, travel / s.speed_deg_s) * s.time_scale

    # -- log -------------------------------------------------------------------------------
    @property
    def moves(self) -> list[Move]:
        with self._lock:
            return list(self._moves)

    def _joints(self, t: float, moves: list[Move]) -> np.ndarray:
        # the move in force at t: the last one that started at or before t
        current = None
        for move in reversed(moves):
            if move.start_s <= t:
                current = move
                break
        if current is None:
            return self._home.copy()
        if t < current.end_s:
            u = (t - current.start_s) / (current.end_s - current.start_s)
            r = current.acceleration_fraction
            s = progress(u, r) if r > 0 else smoothstep(u)
            return current.from_deg + s * (current.to_deg - current.from_deg)
        dt = t - current.end_s
        ring = math.cos(self.omega * dt) * math.exp(-dt / self.tau_s)
        return current.to_deg + current.amplitude_deg * ring

    def joints_at(self, t: float | None = None) -> np.ndarray:
        """True joint angles (6,), deg, at monotonic time t (default now)."""
        t = time.monotonic() if t is None else t
        with self._lock:
            return self._joints(t, self._moves)

    def index_at(self, t: float | None = None) -> int:
        """Index of the move in force at monotonic time t (default now), -1 before any."""
        t = time.monotonic() if t is None else t
        with self._lock:
            for move in reversed(self._moves):
                if move.start_s <= t:
                    return move.index
        return -1

    def moving_at(self, t: float) -> bool:
        """Whether a move was in progress at monotonic time t."""
        with self._lock:
            return any(m.start_s <= t < m.end_s for m in self._moves)

    # -- commands --------------------------------------------------------------------------
    def move(self, target_deg: Sequence[float], wait: bool = True) -> Move:
        """Start a move to `target_deg`; with `wait`, return when the robot arrives."""
        target = np.asarray(target_deg, float).copy()
        if target.shape != (6,) or not np.all(np.isfinite(target)):
            raise ValueError(f"move target must be 6 finite angles, got {target_deg!r}")
        with self._lock:
            now = time.monotonic()
            start = self._joints(now, self._moves)
            duration = self.duration_s(start, target)
            delta = target - start
            travel = float(np.max(np.abs(delta)))
            if travel > 0:
                size = min(1.0, travel / FULL_VIBRATION_MOVE_DEG)
                amplitude = self.settings.vibration_deg * size * delta / travel
            else:
                amplitude = np.zeros(6)
            profile = self.settings.profile
            r = profile.acceleration_fraction(start, target) if profile is not None else 0.0
            move = Move(len(self._moves), now, now + duration, start, target, amplitude,
                        self.wall_offset_s, r)
            self._moves.append(move)
        if wait:
            self._abort.wait(max(0.0, move.end_s - time.monotonic()))
        return move

    def abort(self) -> None:
        """Wake any caller waiting in move() (the cell is shutting down)."""
        self._abort.set()
