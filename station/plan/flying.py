r"""A flying plan: one continuous joint-space path through D-optimal poses, read on the fly.

The waypoints are a D-optimal plan in its visiting order (`station.plan.design`): its
moves are the ones the ordering checked for the cable's clearance. The path is those
moves, each the synchronised trapezoid of `station.plan.motion` at the cell's
joint_speed_fraction (the cable-safe speed of its stop-and-go moves), one after the other
with no settling and no sampling dwell: the indicator is read all along. The robot's
speeds and accelerations are therefore within the limits by construction, and the
cable's path is the checked one; the check here samples the path every `CHECK_STEP_S`
for the cable's speed d|p(q) - P0|/dt (nominal model) against the sensor's rated maximum
and the clearance again (`station.plan.clearance`).

The duration fixes the number of waypoints: a plan of `DESIGN_MIN` poses (the fewest
make_plan designs: more than the identifiable parameters) gives the time per move; a
longer path gets proportionally more D-optimal poses (again, up to `RESIZE_ROUNDS`
plans, while the denser tour's shorter moves leave it short of the duration), a shorter
one the first poses of that tour that fit (fewer waypoints: the readings along the moves
still vary the pose).

On a real cell the path runs as MoveAbsJ moves through fine points (the RAPID module's
StationMove, one target after another without waiting for the station), or streamed as
EGM joint targets; this plan uses the first, whose joint paths are exactly the straight
segments the clearance check sampled, and the EGM connection streams the joints back at
250 Hz either way. Corner zones (z10..z50) would shorten the path further but leave
the straight segments near the corners; see docs/collection.md.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from station.errors import StationError
from station.inputs.bounds import FLYING_S, MAX_CABLE_SPEED_MM_S
from station.model.kinematics import Geometry, forward_position_mm
from station.plan.clearance import check_poses
from station.plan.design import PlanProgress, PlanSettings, make_plan, motion_profile
from station.plan.motion import MotionProfile, progress
from station.robots import load_robot

CHECK_STEP_S = 0.02
DESIGN_MIN = 30  # make_plan needs more poses than the identifiable parameters
MIN_WAYPOINTS = 4
RESIZE_ROUNDS = 3  # plans made to reach the duration (each tour's moves are shorter)
DEFAULT_MAX_CABLE_SPEED_MM_S = 1000.0  # 1 m drawstrings are rated for 1-5 m/s; kept
# well below it, the drum's lag stays a first-order response


@dataclass(frozen=True)
class FlyingPath:
    """A timed joint path: waypoints (K, 6) deg from the start pose (row 0), each move the
    synchronised trapezoid of `profile` (module docstring)."""

    waypoints_deg: np.ndarray
    profile: MotionProfile

    @property
    def move_times_s(self) -> np.ndarray:
        q = self.waypoints_deg
        return np.asarray(self.profile.move_time_s(q[:-1], q[1:]), float).reshape(-1)

    @property
    def knot_times_s(self) -> np.ndarray:
        return np.r_[0.0, np.cumsum(self.move_times_s)]

    @property
    def duration_s(self) -> float:
        return float(self.knot_times_s[-1])

    def joints_at(self, t_s: np.ndarray) -> np.ndarray:
        """Joints (N, 6) at times t_s from the start (held at the ends outside)."""
        t = np.clip(np.atleast_1d(np.asarray(t_s, float)), 0.0, self.duration_s)
        knots, q = self.knot_times_s, self.waypoints_deg
        k = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
        out = np.empty((t.size, 6))
        for move in np.unique(k):
            rows = k == move
            a, b = q[move], q[move + 1]
            span = knots[move + 1] - knots[move]
            if span <= 0:
                out[rows] = b
                continue
            r = self.profile.acceleration_fraction(a, b)
            u = (t[rows] - knots[move]) / span
            out[rows] = a + np.asarray(progress(u, r))[:, None] * (b - a)
        return out

    def samples(self, step_s: float) -> tuple[np.ndarray, np.ndarray]:
        t = np.arange(0.0, self.duration_s + 0.5 * step_s, step_s)
        return t, self.joints_at(t)


@dataclass(frozen=True)
class PathCheck:
    """The cable along the path: its fastest speed and its closest approach to a link."""

    max_cable_speed_mm_s: float
    min_clearance_mm: float
    required_clearance_mm: float
    max_allowed_cable_speed_mm_s: float

    @property
    def ok(self) -> bool:
        return (self.max_cable_speed_mm_s <= self.max_allowed_cable_speed_mm_s
                and self.min_clearance_mm >= self.required_clearance_mm)

    def to_json(self) -> dict:
        return dataclasses.asdict(self) | {"ok": self.ok}


@dataclass(frozen=True)
class FlyingPlan:
    path: FlyingPath  # from the start pose
    check: PathCheck
    condition_number: float

    @property
    def n_waypoints(self) -> int:
        return int(self.path.waypoints_deg.shape[0] - 1)

    @property
    def approach_s(self) -> float:
        """The move from the start pose to the first waypoint."""
        return float(self.path.move_times_s[0])

    @property
    def flying_s(self) -> float:
        """The path after the first waypoint: the time the readings are taken in."""
        return self.path.duration_s - self.approach_s


def cable_length_mm(joints_deg: np.ndarray, settings: PlanSettings) -> np.ndarray:
    """Nominal cable length (N,), mm (hook on the flange, configured anchor and zero)."""
    geometry = Geometry.nominal(load_robot(settings.robot), np.asarray(settings.hook_mm, float))
    p = forward_position_mm(np.radians(np.atleast_2d(joints_deg)), geometry)
    return np.linalg.norm(p - np.asarray(settings.anchor_mm), axis=1) + settings.cable_zero_mm


def check_path(path: FlyingPath, settings: PlanSettings, max_cable_speed_mm_s: float
               ) -> PathCheck:
    """The path's cable speed and clearance (module docstring)."""
    robot = load_robot(settings.robot)
    t, q = path.samples(CHECK_STEP_S)
    cable_speed = np.abs(np.gradient(cable_length_mm(q, settings), t))
    clear = check_poses(robot, q, settings.anchor_mm, settings.hook_mm,
                        settings.workspace.cable_clearance_mm)
    return PathCheck(float(cable_speed.max()), float(clear.min_clearance_mm.min()),
                     settings.workspace.cable_clearance_mm, float(max_cable_speed_mm_s))


def _path(settings: PlanSettings, poses: np.ndarray) -> FlyingPath:
    start = np.asarray(settings.start_deg, float)[None, :]
    return FlyingPath(np.vstack([start, poses]), motion_profile(settings))


def make_flying_plan(settings: PlanSettings, duration_s: float,
                     max_cable_speed_mm_s: float = DEFAULT_MAX_CABLE_SPEED_MM_S, *,
                     progress: PlanProgress | None = None) -> FlyingPlan:
    """The flying plan whose readings take about duration_s (module docstring); the
    duration and the speed within station.inputs.bounds. progress(stage, text): each
    D-optimal plan's stages as they start (`make_plan`)."""
    FLYING_S.check("--flying", float(duration_s))
    MAX_CABLE_SPEED_MM_S.check("--max-cable-speed", float(max_cable_speed_mm_s))
    tell = progress or (lambda stage, text: None)
    tell("flying", f"the time per move from a plan of {DESIGN_MIN} poses")
    base = make_plan(dataclasses.replace(settings, n=DESIGN_MIN), compare_random=False,
                     progress=progress)
    path = _path(settings, base.joints_deg)
    per_move_s = (path.duration_s - path.move_times_s[0]) / max(DESIGN_MIN - 1, 1)
    n = int(round(duration_s / per_move_s)) + 1
    plan = base
    for _ in range(RESIZE_ROUNDS):  # a larger plan's tour has shorter moves: grow it again
        if n <= DESIGN_MIN or n <= plan.joints_deg.shape[0]:
            break
        tell("flying", f"a plan of {n} poses for {duration_s:g} s of path")
        plan = make_plan(dataclasses.replace(settings, n=n), compare_random=False,
                         progress=progress)
        path = _path(settings, plan.joints_deg)
        flown = path.duration_s - path.move_times_s[0]
        if flown >= duration_s:
            break
        n = int(np.ceil(n * duration_s / flown)) + 1
    # the first waypoints whose flying part fits the duration
    flying = path.knot_times_s - path.knot_times_s[1]
    k = max(MIN_WAYPOINTS, int(np.searchsorted(flying, duration_s * (1 + 1e-9), side="right")) - 1)
    path = _path(settings, plan.joints_deg[:k])
    tell("flying", "checking the path's cable speed and clearance")
    check = check_path(path, settings, max_cable_speed_mm_s)
    if not check.ok:
        raise StationError(
            f"--flying {duration_s:g}: the path's cable moves at up to "
            f"{check.max_cable_speed_mm_s:.0f} mm/s (the sensor's limit: "
            f"{max_cable_speed_mm_s:g}) and comes {check.min_clearance_mm:.0f} mm from a link "
            f"(the clearance: {check.required_clearance_mm:g} mm)")
    return FlyingPlan(path, check, plan.condition_number)


def write_path(path: FlyingPath, out: Path) -> None:
    """The path's waypoints and times: t_s,q1..q6 (deg), row 0 the start pose."""
    header = "t_s,q1,q2,q3,q4,q5,q6"
    np.savetxt(out, np.column_stack([path.knot_times_s, path.waypoints_deg]), delimiter=",",
               header=header, comments="", fmt="%.6f")
