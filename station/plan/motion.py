r"""How long the robot takes to move between poses, and a whole collection's robot time.

A joint move (RAPID MoveAbsJ) drives every axis with a trapezoidal speed profile, all
axes synchronised so that they start and arrive together: the move takes as long as its
slowest axis would alone. For axis i with travel D_i = |q_b,i - q_a,i|, speed v_i and
acceleration a_i, the time-optimal trapezoid (a triangle when the axis never reaches v_i)
takes

    T_i = 2 sqrt(D_i / a_i)           if D_i <= v_i^2 / a_i
    T_i = D_i / v_i + v_i / a_i       otherwise,        and T = max_i T_i.

Every axis then follows the slowest axis's normalised profile s(u), u = t / T, with the
acceleration phase r = t_acc / T (1/2 for a triangle):

    s(u) = u^2 / (2 r (1 - r))                 0 <= u <= r
    s(u) = (u - r/2) / (1 - r)                 r <= u <= 1 - r
    s(u) = 1 - (1 - u)^2 / (2 r (1 - r))       1 - r <= u <= 1

so the joint path of a move is the straight segment q_a + s (q_b - q_a) in joint space
(what the cable clearance check samples). The speeds and accelerations are the robot
file's [motion] maxima times the cell's `joint_speed_fraction` (the speed the station's
moves use while the cable is on; the controller's speed override scales both alike).
The virtual cell (`station.sim.motion`) moves with the same profile.

The collection's robot time adds, per pose, the settling (the ring-down after arrival
and then the settle window of stable readings) and the sampling (n readings).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from station.errors import StationError
from station.robots import Robot

HOME_DEG = (0.0, 0.0, 0.0, 0.0, 30.0, 0.0)  # where StationMove starts (its first sm_target)
# Seconds per paired reading (a Modbus RTU length read and a joints read); an estimate for
# the plan, the collection itself measures its own.
READING_S = 0.02
# Time after arrival before the settle window can start filling with still readings
# (the arm's ring-down; the virtual cell's 0.03 deg at tau 0.2 s falls below the
# 0.015 deg peak-to-peak criterion after about 0.3 s).
RINGDOWN_S = 0.3


@dataclass(frozen=True)
class MotionProfile:
    """Per-axis speed (deg/s) and acceleration (deg/s^2) of the robot's joint moves."""

    speed_deg_s: np.ndarray
    accel_deg_s2: np.ndarray

    def __post_init__(self) -> None:
        for name in ("speed_deg_s", "accel_deg_s2"):
            value = np.asarray(getattr(self, name), float)
            if value.shape != (6,) or not np.all(value > 0) or not np.all(np.isfinite(value)):
                raise StationError(f"motion {name} must be 6 positive numbers, got {value}")
            object.__setattr__(self, name, value)

    @classmethod
    def for_robot(cls, robot: Robot, fraction: float = 1.0) -> MotionProfile:
        """The robot file's [motion] limits times `fraction` (0 < fraction <= 1)."""
        if robot.max_speed_deg_s is None or robot.max_accel_deg_s2 is None:
            raise StationError(f"robot {robot.key}: its file has no [motion] axis limits")
        if not 0 < fraction <= 1:
            raise StationError(f"joint_speed_fraction {fraction:g} must be in (0, 1]")
        return cls(robot.max_speed_deg_s * fraction, robot.max_accel_deg_s2 * fraction)

    def axis_times_s(self, travel_deg: np.ndarray) -> np.ndarray:
        """Trapezoid time of each axis (..., 6) for its travel (..., 6), deg."""
        d = np.abs(np.asarray(travel_deg, float))
        v, a = self.speed_deg_s, self.accel_deg_s2
        return np.where(d <= v * v / a, 2.0 * np.sqrt(d / a), d / v + v / a)

    def move_time_s(self, from_deg: np.ndarray, to_deg: np.ndarray) -> np.ndarray | float:
        """Synchronised move time(s): the slowest axis's trapezoid. Broadcasts over poses."""
        times = self.axis_times_s(np.asarray(to_deg, float) - np.asarray(from_deg, float))
        result = np.max(times, axis=-1)
        return float(result) if np.ndim(result) == 0 else result

    def time_matrix_s(self, joints_deg: np.ndarray) -> np.ndarray:
        """Move time between every pair of poses (N, N), s."""
        q = np.asarray(joints_deg, float)
        return np.max(self.axis_times_s(q[:, None, :] - q[None, :, :]), axis=-1)

    def acceleration_fraction(self, from_deg: np.ndarray, to_deg: np.ndarray) -> float:
        """r = t_acc / T of the synchronised move (the slowest axis's profile)."""
        travel = np.abs(np.asarray(to_deg, float) - np.asarray(from_deg, float))
        times = self.axis_times_s(travel)
        k = int(np.argmax(times))
        total = float(times[k])
        if total == 0.0:
            return 0.5
        v, a = self.speed_deg_s[k], self.accel_deg_s2[k]
        t_acc = min(v / a, total / 2.0)
        return float(t_acc / total)


def progress(u: np.ndarray | float, r: float) -> np.ndarray | float:
    """s(u) of the synchronised trapezoid with acceleration fraction r (module docstring)."""
    u = np.clip(u, 0.0, 1.0)
    r = min(max(r, 1e-9), 0.5)
    k = 1.0 / (2.0 * r * (1.0 - r))
    value = np.where(u <= r, k * u * u,
                     np.where(u >= 1.0 - r, 1.0 - k * (1.0 - u) ** 2, (u - r / 2.0) / (1.0 - r)))
    return float(value) if np.ndim(value) == 0 else value


def tour_move_times_s(profile: MotionProfile, joints_deg: np.ndarray,
                      start_deg: Sequence[float] = HOME_DEG) -> np.ndarray:
    """Time of each move (N,) visiting the poses in the given order from `start_deg`."""
    q = np.asarray(joints_deg, float)
    path = np.vstack([np.asarray(start_deg, float)[None, :], q])
    return np.asarray(profile.move_time_s(path[:-1], path[1:]), float).reshape(-1)


@dataclass(frozen=True)
class RobotTime:
    """Estimated robot time of a collection, s."""

    move_s: float
    settle_s: float
    sample_s: float

    @property
    def total_s(self) -> float:
        return self.move_s + self.settle_s + self.sample_s

    def to_json(self) -> dict[str, float]:
        return {"move_s": self.move_s, "settle_s": self.settle_s, "sample_s": self.sample_s,
                "total_s": self.total_s}

    def describe(self) -> str:
        return (f"{self.total_s:.0f} s ({_minutes(self.total_s)}): moves {self.move_s:.0f} s, "
                f"settling {self.settle_s:.0f} s, sampling {self.sample_s:.0f} s")


def _minutes(seconds: float) -> str:
    m, s = divmod(int(round(seconds)), 60)
    return f"{m} min {s:02d} s"


def dwell_s(settle_window_s: float, n_samples: int, sample_interval_s: float = 0.0,
            reading_s: float = READING_S) -> tuple[float, float]:
    """(settle, sample) seconds at one pose for the cell's [collect] settings."""
    settle = RINGDOWN_S + settle_window_s
    sample = n_samples * max(sample_interval_s, reading_s)
    return settle, sample


def collection_time(profile: MotionProfile, joints_deg: np.ndarray, *, settle_window_s: float,
                    n_samples: int, sample_interval_s: float = 0.0,
                    reading_s: float = READING_S,
                    start_deg: Sequence[float] = HOME_DEG) -> RobotTime:
    """Estimated robot time of collecting the poses in order (module docstring)."""
    n = int(np.atleast_2d(joints_deg).shape[0])
    settle, sample = dwell_s(settle_window_s, n_samples, sample_interval_s, reading_s)
    moves = float(np.sum(tour_move_times_s(profile, joints_deg, start_deg)))
    return RobotTime(moves, n * settle, n * sample)


class TimeLeft:
    """Time left of a collection in progress: the model's time for the moves still to make
    (in visiting order) plus the remaining poses times the dwell per pose, measured so far
    (elapsed time less the model's time of the moves made) once a pose is done, the
    estimate (`dwell_s`) before. Times are the run's own (time_scale: the virtual cell's)."""

    def __init__(self, profile: MotionProfile, joints_deg: np.ndarray, todo: Sequence[int], *,
                 dwell_estimate_s: float, start_deg: Sequence[float] = HOME_DEG,
                 time_scale: float = 1.0) -> None:
        q = np.asarray(joints_deg, float)[list(todo)]
        self.moves_s = tour_move_times_s(profile, q, start_deg) * time_scale if len(q) else (
            np.zeros(0))
        self.dwell_estimate_s = dwell_estimate_s * time_scale

    @property
    def n_poses(self) -> int:
        return int(self.moves_s.size)

    def total_s(self) -> float:
        """The whole run's estimate, before it starts."""
        return float(np.sum(self.moves_s) + self.n_poses * self.dwell_estimate_s)

    def left_s(self, done: int, elapsed_s: float) -> float:
        """After `done` poses (accepted or skipped) in `elapsed_s`."""
        done = min(max(done, 0), self.n_poses)
        dwell = self.dwell_estimate_s
        if done:
            dwell = max((elapsed_s - float(np.sum(self.moves_s[:done]))) / done, 0.0)
        return float(np.sum(self.moves_s[done:]) + (self.n_poses - done) * dwell)
