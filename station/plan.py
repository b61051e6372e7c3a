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

Plan CSV: header `index,q1,q2,q3,q4,q5,q6` (deg). A plan can also be read from a
RobotCali CSV or a session (its measured poses' targets), to measure the same poses again.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from station.errors import StationError
from station.identify.identifiability import base_parameters
from station.kinematics import Geometry, forward_position_mm
from station.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout
from station.robots import Robot, load_robot

PLAN_COLUMNS = ("index", "q1", "q2", "q3", "q4", "q5", "q6")
NUISANCE = np.r_[np.arange(24, 27), CABLE_ZERO]
DECIMALS = 4  # plan angles are written with 0.0001 deg resolution


@dataclass(frozen=True)
class Workspace:
    """Where the robot may go while the cable is on (base frame, mm and deg)."""

    box_min_mm: tuple[float, float, float] = (-250.0, -600.0, 80.0)
    box_max_mm: tuple[float, float, float] = (650.0, 600.0, 800.0)
    min_radius_mm: float = 150.0  # hook at least this far from the base's z axis
    min_abs_q5_deg: float = 10.0  # wrist singularity at q5 = 0
    joint_margin_deg: float = 5.0  # stay this far inside the joint limits
    # optional narrower ranges than the limits (e.g. q6 within +-180), None = limits
    joint_min_deg: tuple[float, ...] | None = (-165.0, -110.0, -110.0, -160.0, -120.0, -180.0)
    joint_max_deg: tuple[float, ...] | None = (165.0, 110.0, 70.0, 160.0, 120.0, 180.0)


@dataclass(frozen=True)
class PlanSettings:
    """Inputs of `make_plan` (see fixtures/cells/*.toml [geometry] and [workspace])."""

    n: int = 120
    robot: str = "irb120"
    anchor_mm: tuple[float, float, float] = (400.0, -300.0, 0.0)
    hook_mm: tuple[float, float, float] = (25.0, 0.0, 45.0)
    cable_zero_mm: float = -50.0
    cable_range_mm: tuple[float, float] = (100.0, 1000.0)
    workspace: Workspace = field(default_factory=Workspace)
    pool_size: int = 3000
    seed: int = 0
    max_exchange_passes: int = 6


@dataclass(frozen=True)
class Plan:
    """A pose plan and how identifiable it makes the parameters."""

    joints_deg: np.ndarray  # (N, 6)
    condition_number: float
    random_condition_number: float | None
    log_det: float
    base_names: tuple[str, ...]
    source: str = ""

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
    low, high = robot.joint_min_deg, robot.joint_max_deg
    tests = [
        (np.all((q >= low) & (q <= high), axis=1), "outside the joint limits"),
        (np.abs(q[:, 4]) >= ws.min_abs_q5_deg,
         f"|q5| below {ws.min_abs_q5_deg:g} deg (wrist singularity)"),
        (np.all((p >= ws.box_min_mm) & (p <= ws.box_max_mm), axis=1),
         "hook outside the workspace box"),
        (np.hypot(p[:, 0], p[:, 1]) >= ws.min_radius_mm, "hook too close to the base axis"),
        ((length >= settings.cable_range_mm[0]) & (length <= settings.cable_range_mm[1]),
         "cable length outside the sensor's range"),
    ]
    ok = np.ones(q.shape[0], bool)
    reasons = [""] * q.shape[0]
    for passed, why in tests:
        for i in np.flatnonzero(ok & ~passed):
            reasons[i] = why
        ok &= passed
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
    raise StationError(
        f"only {count} of {200 * max(4 * size, 1000)} random poses satisfy the workspace, the "
        f"joint limits and the cable range "
        f"{settings.cable_range_mm[0]:g}..{settings.cable_range_mm[1]:g} mm "
        f"with the anchor at {','.join(f'{v:g}' for v in settings.anchor_mm)} mm: check them"
    )


def identification_jacobian(joints_deg: np.ndarray, settings: PlanSettings,
                            layout: ParameterLayout | None = None) -> np.ndarray:
    """dL/dparameters (N, 31) at the nominal parameters (the `joints` model)."""
    from station.data import PoseData
    from station.measurement import CableModel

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


def d_optimal(scaled: np.ndarray, n: int, max_passes: int = 6) -> np.ndarray:
    """Indices of n rows of `scaled` (M, p) maximising log det of their information matrix:
    greedy forward selection, then exchange passes (see the module docstring)."""
    m, p = scaled.shape
    if n > m:
        raise StationError(f"cannot choose {n} poses from a pool of {m}")
    ridge = 1e-6 * float(np.mean(np.sum(scaled**2, axis=1)))
    m_inv = np.eye(p) / ridge
    chosen = np.zeros(m, bool)
    order: list[int] = []
    for _ in range(n):
        d = np.einsum("ij,jk,ik->i", scaled, m_inv, scaled)
        d[chosen] = -np.inf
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


def make_plan(settings: PlanSettings, *, compare_random: bool = True) -> Plan:
    """A D-optimal plan of `settings.n` poses (see the module docstring)."""
    if settings.n < 1:
        raise StationError(f"--n {settings.n}: a plan needs at least one pose")
    robot = load_robot(settings.robot)
    layout = ParameterLayout.for_robot(robot)
    rng = np.random.default_rng(settings.seed)
    pool_size = max(settings.pool_size, 4 * settings.n)
    pool = candidate_pool(settings, pool_size, rng, robot)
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
    chosen = d_optimal(scaled, settings.n, settings.max_exchange_passes)
    joints = pool[chosen]
    random_cond = None
    if compare_random:
        random_rows = rng.choice(pool_size, settings.n, replace=False)
        random_cond = condition_number(pool_jac[random_rows])
    return Plan(
        joints_deg=joints,
        condition_number=condition_number(pool_jac[chosen]),
        random_condition_number=random_cond,
        log_det=_log_det(scaled[chosen]),
        base_names=tuple(layout.names[i] for i in base),
        source="d-optimal",
    )


def plan_condition_number(joints_deg: np.ndarray, settings: PlanSettings) -> float:
    """Condition number of a given set of poses on the base set of a large random pool."""
    robot = load_robot(settings.robot)
    layout = ParameterLayout.for_robot(robot)
    pool = candidate_pool(settings, 2000, np.random.default_rng(12345), robot)
    jac = identification_jacobian(pool, settings, layout)
    base = base_parameters(jac, list(layout.names), np.arange(N_PARAMETERS), forced=NUISANCE).base
    return condition_number(identification_jacobian(joints_deg, settings, layout)[:, base])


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
    if path.suffix.lower() in (".h5", ".hdf5"):
        from station.session import read_session

        session = read_session(path)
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
            try:
                value = float(text)
            except ValueError:
                raise StationError(
                    f"{path}: line {line}, column q{k + 1}: {text!r} is not a number"
                ) from None
            if not math.isfinite(value):
                raise StationError(f"{path}: line {line}, column q{k + 1}: {text!r} is not finite")
            joints[line - 2, k] = value
    if joints.shape[0] == 0:
        raise StationError(f"{path}: the plan has no poses")
    return joints
