r"""Pose plans: joint-space poses chosen to make the calibration parameters identifiable.

A plan is N joint-space poses (deg) inside the joint limits, the cable's measuring range
and a safe workspace (a box for the hook, a minimum distance from the base axis, the
wrist away from its singularity |q5| >= min). They are picked from a pool of random
feasible candidates by D-optimal design on the identification Jacobian:

    J_s = J[:, base] / rms_pool(J[:, base])          column-scaled, as in identifiability.py
    maximise  log det( sum_{i in plan} j_i j_i^T )  (the information matrix of the plan)

`base` is the numerical base parameter set of the whole pool (QR with column pivoting,
`station.identify.identifiability.base_parameters`, anchor and cable zero forced).
Greedy forward selection uses the determinant lemma det(M + j j^T) = det(M) (1 + j^T
M^-1 j) with Sherman-Morrison updates of M^-1, then exchange passes (remove each pose,
add the best candidate) until no swap improves log det (Fedorov 1972; Atkinson, Donev &
Tobias, "Optimum Experimental Designs", ch. 12). The figure reported is the condition
number of the plan's own column-scaled Jacobian on the base set, beside that of a random
plan of the same size drawn from the same pool.

The pool admits only poses whose cable keeps `cable_clearance_mm` from every link
(`station.plan.clearance`). The chosen poses are then ordered for motion time from the
start pose (`station.plan.order` on the move times of `station.plan.motion`); a move whose
joint path would bring the cable closer than the clearance is avoided by the ordering
where it can, and where it cannot the pose it leads to is dropped and named. The plan CSV
is written in visiting order; the collection (and a resumed one) visits it in that order.

Plan CSV: header `index,q1,q2,q3,q4,q5,q6` (deg). A plan can also be read from a
RobotCali CSV or a session (its measured poses' targets), to measure the same poses again.
"""

from __future__ import annotations

import csv
import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from station import session as session_store  # lazy (PEP 562): h5py when a session is read
from station.errors import StationError
from station.identify.identifiability import base_parameters
from station.inputs.numbers import finite_number
from station.model.data import PoseData
from station.model.kinematics import Geometry, forward_position_mm
from station.model.measurement import CableModel
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout
from station.plan.clearance import check_moves, check_poses
from station.plan.motion import (
    HOME_DEG,
    MotionProfile,
    RobotTime,
    collection_time,
    tour_move_times_s,
)
from station.plan.order import order_tour
from station.robots import Robot, load_robot
from station.session.pose_files import is_session_path

PLAN_COLUMNS = ("index", "q1", "q2", "q3", "q4", "q5", "q6")
NUISANCE = np.r_[np.arange(24, 27), CABLE_ZERO]
DECIMALS = 4  # plan angles are written with 0.0001 deg resolution


@dataclass(frozen=True)
class Workspace:
    """Where the robot may go while the cable is on, and how fast (base frame, mm, deg)."""

    box_min_mm: tuple[float, float, float] = (-250.0, -600.0, 80.0)
    box_max_mm: tuple[float, float, float] = (650.0, 600.0, 800.0)
    min_radius_mm: float = 150.0  # hook at least this far from the base's z axis
    min_abs_q5_deg: float = 10.0  # wrist singularity at q5 = 0
    joint_margin_deg: float = 5.0  # stay this far inside the joint limits
    # optional narrower ranges than the limits (e.g. q6 within +-180), None = limits
    joint_min_deg: tuple[float, ...] | None = (-165.0, -110.0, -110.0, -160.0, -120.0, -180.0)
    joint_max_deg: tuple[float, ...] | None = (165.0, 110.0, 70.0, 160.0, 120.0, 180.0)
    cable_clearance_mm: float = 20.0  # the cable at least this far from every link capsule
    # the moves run at this fraction of the robot file's [motion] axis speeds and
    # accelerations while the cable is on (0.24: 60 deg/s on the IRB 120's axes 1-3)
    joint_speed_fraction: float = 0.24

    def __post_init__(self) -> None:
        if not self.cable_clearance_mm >= 0:
            raise ValueError(f"cable_clearance_mm must be >= 0, got {self.cable_clearance_mm!r}")
        if not 0 < self.joint_speed_fraction <= 1:
            raise ValueError(f"joint_speed_fraction must be in (0, 1], got "
                             f"{self.joint_speed_fraction!r}")


@dataclass(frozen=True)
class PlanSettings:
    """Inputs of `make_plan` (see fixtures/cells/*.toml [geometry] and [workspace])."""

    n: int = 120
    robot: str = "irb120"
    anchor_mm: tuple[float, float, float] = (400.0, -300.0, 0.0)
    hook_mm: tuple[float, float, float] = (25.0, 0.0, 45.0)
    cable_zero_mm: float = -50.0
    cable_range_mm: tuple[float, float] = (100.0, 1000.0)
    # the nominal length is kept this far inside the range: the real anchor, hook and zero
    # differ from the nominal ones (config.range_margin_mm: 3 sigma of their tolerances)
    cable_range_margin_mm: float = 0.0
    workspace: Workspace = field(default_factory=Workspace)
    pool_size: int = 3000
    seed: int = 0
    max_exchange_passes: int = 6
    order_restarts: int = 4  # tours tried by the ordering (station.plan.order)
    start_deg: tuple[float, ...] = HOME_DEG  # where the robot stands before the first pose


@dataclass(frozen=True)
class Plan:
    """A pose plan and how identifiable it makes the parameters."""

    joints_deg: np.ndarray  # (N, 6)
    condition_number: float
    random_condition_number: float | None
    log_det: float
    base_names: tuple[str, ...]
    source: str = ""
    motion_time_s: float | None = None  # the moves in visiting order, from the start pose
    unordered_motion_time_s: float | None = None  # in the order D-optimal chose them
    dropped: tuple[str, ...] = ()  # poses replaced or left out by the ordering, and why

    @property
    def n_poses(self) -> int:
        return int(self.joints_deg.shape[0])


def joint_ranges(robot: Robot, workspace: Workspace) -> tuple[np.ndarray, np.ndarray]:
    """Sampling range per joint: the limits (narrowed by the workspace) less the margin."""
    low, high = robot.joint_min_deg.copy(), robot.joint_max_deg.copy()
    if workspace.joint_min_deg is not None:
        low = np.maximum(low, np.asarray(workspace.joint_min_deg, float))
    if workspace.joint_max_deg is not None:
        high = np.minimum(high, np.asarray(workspace.joint_max_deg, float))
    return low + workspace.joint_margin_deg, high - workspace.joint_margin_deg


def usable_cable_range_mm(settings: PlanSettings) -> tuple[float, float]:
    """The sensor's range less the margin at both ends (the whole range if it is too short
    for the margin: the margin is a safety, not a reason to refuse every pose)."""
    low, high = settings.cable_range_mm
    margin = settings.cable_range_margin_mm
    return (low + margin, high - margin) if high - low > 4 * margin else (low, high)


def _nominal_values(settings: PlanSettings) -> np.ndarray:
    values = np.zeros(N_PARAMETERS)
    values[ANCHOR] = settings.anchor_mm
    values[HOOK] = settings.hook_mm
    values[CABLE_ZERO] = settings.cable_zero_mm
    return values


def feasible(joints_deg: np.ndarray, settings: PlanSettings, robot: Robot | None = None
             ) -> tuple[np.ndarray, list[str]]:
    """Mask of poses (N,) that satisfy every constraint, and for each pose the first
    constraint it breaks ("" if none), using the nominal model."""
    robot = robot or load_robot(settings.robot)
    ws = settings.workspace
    q = np.atleast_2d(np.asarray(joints_deg, float))
    geometry = Geometry.nominal(robot, np.asarray(settings.hook_mm, float))
    p = forward_position_mm(np.radians(q), geometry)
    length = np.linalg.norm(p - np.asarray(settings.anchor_mm), axis=1) + settings.cable_zero_mm
    low_mm, high_mm = usable_cable_range_mm(settings)
    low, high = robot.joint_min_deg, robot.joint_max_deg
    tests = [
        (np.all((q >= low) & (q <= high), axis=1), "outside the joint limits"),
        (np.abs(q[:, 4]) >= ws.min_abs_q5_deg,
         f"|q5| below {ws.min_abs_q5_deg:g} deg (wrist singularity)"),
        (np.all((p >= ws.box_min_mm) & (p <= ws.box_max_mm), axis=1),
         "hook outside the workspace box"),
        (np.hypot(p[:, 0], p[:, 1]) >= ws.min_radius_mm, "hook too close to the base axis"),
        ((length >= low_mm) & (length <= high_mm),
         f"cable length outside {low_mm:g}..{high_mm:g} mm (the sensor's range less the "
         "margin for the nominal geometry's tolerances)"),
    ]
    ok = np.ones(q.shape[0], bool)
    reasons = [""] * q.shape[0]
    for passed, why in tests:
        for i in np.flatnonzero(ok & ~passed):
            reasons[i] = why
        ok &= passed
    inside = np.flatnonzero(ok)  # the clearance only where everything else holds
    clear = check_poses(robot, q[inside], settings.anchor_mm, settings.hook_mm,
                        ws.cable_clearance_mm)
    for k in np.flatnonzero(~clear.ok):
        reasons[inside[k]] = clear.reason(robot, int(k))
    ok[inside[~clear.ok]] = False
    return ok, reasons


def candidate_pool(settings: PlanSettings, size: int, rng: np.random.Generator,
                   robot: Robot | None = None) -> np.ndarray:
    """`size` random feasible poses (deg), uniform in the joint ranges, rounded."""
    robot = robot or load_robot(settings.robot)
    low, high = joint_ranges(robot, settings.workspace)
    found: list[np.ndarray] = []
    count = 0
    for _ in range(200):
        q = np.round(rng.uniform(low, high, (max(4 * size, 1000), 6)), DECIMALS)
        ok, _ = feasible(q, settings, robot)
        found.append(q[ok])
        count += int(ok.sum())
        if count >= size:
            return np.concatenate(found)[:size]
    low_mm, high_mm = usable_cable_range_mm(settings)
    raise StationError(
        f"only {count} of {200 * max(4 * size, 1000)} random poses satisfy the workspace, the "
        f"joint limits and the cable range {low_mm:g}..{high_mm:g} mm "
        f"with the anchor at {','.join(f'{v:g}' for v in settings.anchor_mm)} mm: check them"
    )


def identification_jacobian(joints_deg: np.ndarray, settings: PlanSettings,
                            layout: ParameterLayout | None = None) -> np.ndarray:
    """dL/dparameters (N, 31) at the nominal parameters (the `joints` model)."""
    layout = layout or ParameterLayout.for_robot(load_robot(settings.robot))
    q = np.atleast_2d(np.asarray(joints_deg, float))
    data = PoseData(q, np.ones(q.shape[0]))
    return CableModel(layout, data, "joints").predict_and_jacobian(_nominal_values(settings))[1]


def condition_number(jac: np.ndarray) -> float:
    """Condition number of a Jacobian with its columns scaled to unit norm."""
    norms = np.linalg.norm(jac, axis=0)
    if np.any(norms == 0):
        return math.inf
    s = np.linalg.svd(jac / norms, compute_uv=False)
    return float(s[0] / s[-1]) if s[-1] > 0 else math.inf


def _log_det(rows: np.ndarray) -> float:
    sign, value = np.linalg.slogdet(rows.T @ rows)
    return float(value) if sign > 0 else -math.inf


def d_optimal(scaled: np.ndarray, n: int, max_passes: int = 6,
              excluded: np.ndarray | None = None, initial: np.ndarray | None = None
              ) -> np.ndarray:
    """Indices of n rows of `scaled` (M, p) maximising log det of their information matrix:
    greedy forward selection (continuing from the rows `initial`, if given), then exchange
    passes (see the module docstring). Rows marked in `excluded` (M,) are never chosen."""
    m, p = scaled.shape
    available = m - (0 if excluded is None else int(np.sum(excluded)))
    if n > available:
        raise StationError(f"cannot choose {n} poses from a pool of {available}")
    ridge = 1e-6 * float(np.mean(np.sum(scaled**2, axis=1)))
    chosen = np.zeros(m, bool)
    order: list[int] = [] if initial is None else [int(k) for k in initial]
    chosen[order] = True
    start = scaled[order]
    m_inv = np.linalg.inv(ridge * np.eye(p) + start.T @ start)
    for _ in range(n - len(order)):
        d = np.einsum("ij,jk,ik->i", scaled, m_inv, scaled)
        d[chosen] = -np.inf
        if excluded is not None:
            d[excluded] = -np.inf
        k = int(np.argmax(d))
        order.append(k)
        chosen[k] = True
        v = m_inv @ scaled[k]
        m_inv -= np.outer(v, v) / (1.0 + scaled[k] @ v)
    info = scaled[order].T @ scaled[order]
    for _ in range(max_passes):
        swapped = False
        for slot in range(n):
            out = order[slot]
            reduced = info - np.outer(scaled[out], scaled[out])
            try:
                r_inv = np.linalg.inv(reduced + ridge * np.eye(p))
            except np.linalg.LinAlgError:
                continue
            d = np.einsum("ij,jk,ik->i", scaled, r_inv, scaled)
            d[chosen] = -np.inf
            if excluded is not None:
                d[excluded] = -np.inf
            d[out] = r_inv_d = float(scaled[out] @ r_inv @ scaled[out])
            k = int(np.argmax(d))
            if k != out and d[k] > r_inv_d * (1 + 1e-9) + 1e-12:
                chosen[out], chosen[k] = False, True
                order[slot] = k
                info = reduced + np.outer(scaled[k], scaled[k])
                swapped = True
        if not swapped:
            break
    return np.array(order)


# The stages of make_plan, in order, as its `progress` callback names them (a refill
# repeats "choose" and "order" for the poses no clear move reaches).
PLAN_STAGES = ("pool", "base", "choose", "order")
PlanProgress = Callable[[str, str], None]  # (stage, what it does, in words)


def make_plan(settings: PlanSettings, *, compare_random: bool = True,
              progress: PlanProgress | None = None) -> Plan:
    """A D-optimal plan of `settings.n` poses (see the module docstring); `progress` hears
    each stage as it starts (PLAN_STAGES)."""
    if settings.n < 1:
        raise StationError(f"--n {settings.n}: a plan needs at least one pose")
    tell = progress or (lambda stage, text: None)
    robot = load_robot(settings.robot)
    layout = ParameterLayout.for_robot(robot)
    rng = np.random.default_rng(settings.seed)
    pool_size = max(settings.pool_size, 4 * settings.n)
    tell("pool", f"{pool_size} random candidate poses inside the workspace, the joint limits "
                 "and the cable range")
    pool = candidate_pool(settings, pool_size, rng, robot)
    tell("base", "the parameters these poses can identify (numerical rank)")
    jac = identification_jacobian(pool, settings, layout)
    found = base_parameters(jac, list(layout.names), np.arange(N_PARAMETERS), forced=NUISANCE)
    base = found.base
    if settings.n <= base.size:
        raise StationError(
            f"--n {settings.n}: need more poses than the {base.size} identifiable parameters"
        )
    pool_jac = jac[:, base]
    rms = np.sqrt(np.mean(pool_jac**2, axis=0))
    scaled = pool_jac / rms
    random_cond = None
    if compare_random:
        random_rows = rng.choice(pool_size, settings.n, replace=False)
        random_cond = condition_number(pool_jac[random_rows])
    profile = motion_profile(settings, robot)
    excluded = np.zeros(pool_size, bool)
    notes: list[str] = []
    tell("choose", f"{settings.n} poses of the {pool_size} that determine the "
                   f"{base.size} parameters best (D-optimal exchange)")
    chosen = d_optimal(scaled, settings.n, settings.max_exchange_passes)
    for attempt in range(1, REFILL_ROUNDS + 1):
        tell("order", "the visiting order of least motion time, every move's cable clear of "
                      "the links" + (f" (again, round {attempt})" if attempt > 1 else ""))
        tour = order_poses(pool[chosen], settings, robot)
        if not tour.dropped:
            break
        if attempt == REFILL_ROUNDS:
            notes.extend(f"{text}: dropped" for text in tour.dropped)
            break
        # poses no clear move reaches: replace them (exchange from the rest), order again
        notes.extend(f"{text}: another pose chosen instead" for text in tour.dropped)
        excluded[chosen[list(tour.dropped_indices)]] = True
        kept = np.delete(chosen, list(tour.dropped_indices))
        tell("choose", f"{len(tour.dropped)} other pose(s) instead of those no clear move "
                       "reaches")
        chosen = d_optimal(scaled, settings.n, 1, excluded, kept)
    in_selection_order = np.sort(tour.order)  # d_optimal's order, without dropped poses
    unordered = float(np.sum(tour_move_times_s(profile, pool[chosen[in_selection_order]],
                                               settings.start_deg)))
    chosen = chosen[tour.order]
    return Plan(
        joints_deg=pool[chosen],
        condition_number=condition_number(pool_jac[chosen]),
        random_condition_number=random_cond,
        log_det=_log_det(scaled[chosen]),
        base_names=tuple(layout.names[i] for i in base),
        source="d-optimal",
        motion_time_s=tour.motion_time_s,
        unordered_motion_time_s=unordered,
        dropped=tuple(notes),
    )


# -- visiting order ------------------------------------------------------------------------

FORBIDDEN_MOVE_S = 1e4  # added to a move the cable clearance forbids (plan_order docstring)
REFILL_ROUNDS = 8  # times the plan is chosen again without poses the ordering had to drop
NEAREST_CHECKED = 30  # moves to this many nearest poses are checked before the search


class _MoveChecks:
    """Which moves between `nodes` keep the cable clear, checked as they are needed."""

    def __init__(self, robot: Robot, nodes: np.ndarray, settings: PlanSettings) -> None:
        self.robot, self.nodes, self.settings = robot, nodes, settings
        m = nodes.shape[0]
        self.known = np.eye(m, dtype=bool)
        self.clear = np.zeros((m, m), bool)  # a pose to itself is no move
        self._reasons: dict[tuple[int, int], str] = {}

    def check(self, a: np.ndarray, b: np.ndarray) -> None:
        pairs = np.unique(np.sort(np.stack([np.asarray(a), np.asarray(b)], axis=1), axis=1),
                          axis=0)
        pairs = pairs[~self.known[pairs[:, 0], pairs[:, 1]]]
        if pairs.size == 0:
            return
        s = self.settings
        result = check_moves(self.robot, self.nodes[pairs[:, 0]], self.nodes[pairs[:, 1]],
                             s.anchor_mm, s.hook_mm, s.workspace.cable_clearance_mm)
        for (i, j), k in zip(pairs, range(pairs.shape[0]), strict=True):
            self.known[i, j] = self.known[j, i] = True
            self.clear[i, j] = self.clear[j, i] = bool(result.ok[k])
            if not result.ok[k]:
                self._reasons[(int(i), int(j))] = result.reason(self.robot, k)

    def reason(self, a: int, b: int) -> str:
        return self._reasons.get((min(a, b), max(a, b)), "")


@dataclass(frozen=True)
class Tour:
    """The visiting order of some poses: indices into them, the poses dropped and why."""

    order: np.ndarray
    motion_time_s: float
    dropped: tuple[str, ...] = ()
    dropped_indices: tuple[int, ...] = ()


def motion_profile(settings: PlanSettings, robot: Robot | None = None) -> MotionProfile:
    """The axis speeds and accelerations the cell's moves use (robot file x fraction)."""
    robot = robot or load_robot(settings.robot)
    return MotionProfile.for_robot(robot, settings.workspace.joint_speed_fraction)


def order_poses(joints_deg: np.ndarray, settings: PlanSettings, robot: Robot | None = None,
                max_rounds: int = 30) -> Tour:
    """Order poses for motion time from `settings.start_deg`, every move's cable path clear
    of the links (module docstring). Poses that only a violating move can reach are
    dropped, each with the reason."""
    robot = robot or load_robot(settings.robot)
    q = np.atleast_2d(np.asarray(joints_deg, float))
    profile = motion_profile(settings, robot)
    nodes = np.vstack([np.asarray(settings.start_deg, float)[None, :], q])
    cost = profile.time_matrix_s(nodes)
    checks = _MoveChecks(robot, nodes, settings)
    near = np.argsort(cost, axis=1)[:, 1 : NEAREST_CHECKED + 1]  # short moves make short tours
    checks.check(np.repeat(np.arange(nodes.shape[0]), near.shape[1]), near.reshape(-1))
    keep = np.ones(nodes.shape[0], bool)
    dropped: list[str] = []
    dropped_at: list[int] = []
    path = np.arange(nodes.shape[0])
    for _ in range(max_rounds):
        alive = np.flatnonzero(keep)
        sub_known = checks.known[np.ix_(alive, alive)]
        sub_clear = checks.clear[np.ix_(alive, alive)]
        # a move not checked yet costs less than a violation, more than any detour
        penalty = np.where(sub_clear, 0.0, np.where(sub_known, FORBIDDEN_MOVE_S,
                                                     0.1 * FORBIDDEN_MOVE_S))
        path = alive[order_tour(cost[np.ix_(alive, alive)] + penalty, 0,
                                restarts=settings.order_restarts, seed=settings.seed)]
        a, b = path[:-1], path[1:]
        if np.all(checks.clear[a, b]):
            break
        unknown = ~checks.known[a, b]
        if unknown.any():  # check every move from the poses those moves join, search again
            ends = np.unique(np.concatenate([a[unknown], b[unknown]]))
            checks.check(np.repeat(ends, alive.size), np.tile(alive, ends.size))
            continue
        # the search could not avoid known violations: check the other moves to the poses
        # they reach; if that finds none, drop those poses
        victims = [int(b[k]) for k in np.flatnonzero(~checks.clear[a, b])]
        found = False
        for victim in victims:
            before = int(np.sum(checks.clear[victim]))
            others = np.flatnonzero(keep & ~checks.known[victim])
            checks.check(np.full(others.size, victim), others)
            found |= int(np.sum(checks.clear[victim])) > before
        if found:
            continue
        for k in np.flatnonzero(~checks.clear[a, b]):
            victim = int(b[k])
            if keep[victim]:
                keep[victim] = False
                dropped_at.append(victim - 1)
                dropped.append(f"pose {np.round(nodes[victim], 2).tolist()} deg: the ordering "
                               f"found no way to it with the cable clear (the planned move: "
                               f"{checks.reason(int(a[k]), victim)})")
    else:
        raise StationError(f"could not order the {q.shape[0]} poses with every move's cable "
                           f"clear of the links in {max_rounds} rounds")
    order = path[1:] - 1
    time_s = float(np.sum(tour_move_times_s(profile, q[order], settings.start_deg)))
    return Tour(order=order, motion_time_s=time_s, dropped=tuple(dropped),
                dropped_indices=tuple(dropped_at))


def plan_condition_number(joints_deg: np.ndarray, settings: PlanSettings) -> float:
    """Condition number of a given set of poses on the base set of a large random pool."""
    robot = load_robot(settings.robot)
    layout = ParameterLayout.for_robot(robot)
    pool = candidate_pool(settings, 2000, np.random.default_rng(12345), robot)
    jac = identification_jacobian(pool, settings, layout)
    base = base_parameters(jac, list(layout.names), np.arange(N_PARAMETERS), forced=NUISANCE).base
    return condition_number(identification_jacobian(joints_deg, settings, layout)[:, base])


def estimate_robot_time(joints_deg: np.ndarray, settings: PlanSettings, collect) -> RobotTime:
    """The collection's robot time visiting the poses in order at the cell's [collect]
    settings (a `station.collect.procedure.CollectSettings`), see `station.plan.motion`."""
    return collection_time(motion_profile(settings), joints_deg,
                           settle_window_s=collect.settle_window_s, n_samples=collect.n_samples,
                           sample_interval_s=collect.sample_interval_s,
                           start_deg=settings.start_deg)


def check_plan_clearance(joints_deg: np.ndarray, settings: PlanSettings, where: str = "plan",
                         robot: Robot | None = None) -> None:
    """Refuse a given plan (StationError naming the first pose or move) whose cable comes
    closer to a link than the clearance, at a pose or on a move in the plan's order."""
    robot = robot or load_robot(settings.robot)
    q = np.atleast_2d(np.asarray(joints_deg, float))
    clearance = settings.workspace.cable_clearance_mm
    poses = check_poses(robot, q, settings.anchor_mm, settings.hook_mm, clearance)
    bad = np.flatnonzero(~poses.ok)
    if bad.size:
        i = int(bad[0])
        more = f" (and {bad.size - 1} more)" if bad.size > 1 else ""
        raise StationError(f"{where}: pose {i} {np.round(q[i], 3).tolist()}: "
                           f"{poses.reason(robot, i)}{more}")
    path = np.vstack([np.asarray(settings.start_deg, float)[None, :], q])
    moves = check_moves(robot, path[:-1], path[1:], settings.anchor_mm, settings.hook_mm,
                        clearance)
    bad = np.flatnonzero(~moves.ok)
    if bad.size:
        k = int(bad[0])
        origin = "the start pose" if k == 0 else f"pose {k - 1}"
        more = f" (and {bad.size - 1} more moves)" if bad.size > 1 else ""
        raise StationError(f"{where}: the move from {origin} to pose {k}: "
                           f"{moves.reason(robot, k)}{more}")


# -- files -------------------------------------------------------------------------------

def write_plan(joints_deg: np.ndarray, path: str | Path) -> None:
    """Write a plan CSV: header index,q1..q6, angles in deg."""
    path = Path(path)
    try:
        with path.open("w", newline="", encoding="utf-8") as handle:
            writer = csv.writer(handle)
            writer.writerow(PLAN_COLUMNS)
            for i, q in enumerate(np.asarray(joints_deg, float)):
                writer.writerow([i, *(f"{v:.{DECIMALS}f}" for v in q)])
    except OSError as exc:
        raise StationError(f"{path}: cannot write the plan ({exc.strerror or exc})") from None


def read_plan(path: str | Path, robot: str | Robot = "irb120") -> np.ndarray:
    """Joint targets (N, 6), deg, from a plan CSV, a RobotCali CSV or a session file."""
    path = Path(path)
    if not path.is_file():
        raise StationError(f"{path}: no such plan file")
    if is_session_path(path):
        session = session_store.read_session(path)
        if session.n_poses == 0:
            raise StationError(f"{path}: the session has no measured poses to re-measure")
        joints = session.plan_joints_deg[np.asarray(session.poses.plan_index, int)]
    else:
        joints = _read_plan_csv(path)
    robot = robot if isinstance(robot, Robot) else load_robot(robot)
    inside = (joints >= robot.joint_min_deg) & (joints <= robot.joint_max_deg)
    bad = np.flatnonzero(~np.all(inside, axis=1))
    if bad.size:
        raise StationError(
            f"{path}: pose {int(bad[0])} {np.round(joints[bad[0]], 3).tolist()} is outside the "
            f"{robot.model} joint limits"
        )
    return joints


def _read_plan_csv(path: Path) -> np.ndarray:
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = [row for row in csv.reader(handle) if row]
    except (OSError, UnicodeDecodeError) as exc:
        raise StationError(f"{path}: cannot read as a CSV text file ({exc})") from None
    if not rows:
        raise StationError(f"{path}: empty file, expected header {','.join(PLAN_COLUMNS)}")
    header = [name.strip() for name in rows[0]]
    missing = [c for c in PLAN_COLUMNS[1:] if c not in header]
    if missing:
        raise StationError(
            f"{path}: missing column(s) {','.join(missing)}; "
            f"expected header {','.join(PLAN_COLUMNS)}"
        )
    columns = [header.index(c) for c in PLAN_COLUMNS[1:]]
    joints = np.empty((len(rows) - 1, 6))
    for line, row in enumerate(rows[1:], start=2):
        for k, column in enumerate(columns):
            text = row[column].strip() if column < len(row) else ""
            joints[line - 2, k] = finite_number(text, f"{path}: line {line}, column q{k + 1}")
    if joints.shape[0] == 0:
        raise StationError(f"{path}: the plan has no poses")
    return joints
