r"""The validation run: does the compensated robot put the TCP where the program says?

On fresh poses (seeded, inside the calibration's envelope and none of its training poses,
spread by farthest-point sampling), the station moves the robot, with the same per-pose
procedure as a calibration (settle, sample, check), first to the compensated joints q'
(`station.compensate`), then, in a second pass, to the uncompensated ones q, into a
session of its own. The TCP is the hook. Each pass ends with 3 of its poses visited
5 times more, cycling through them (ISO 9283's pose repeatability, here along the cable).

The intended point of pose i is the nominal model's, p_i = FK_nominal(q_i) * hook, and
its expected cable length is L_i = |p_i - P0| + l0 with the calibration's anchor P0, cable
zero l0 and hook. Measured minus expected, per pass, gives {rmse_mm, mean_abs_mm,
max_mm}: the distance error along the cable (ISO 9283 distance accuracy, one direction).
Repeatability per repeated pose, from its visits' lengths L_v:
    l_v = |L_v - mean(L)|,   RP = mean(l) + 3 std(l)        (ISO 9283 RP, along the cable)
and `repeatability_mm` is the largest of the three.

In the virtual cell the true hook position is known: `truth_3d_mm` is the 3D distance of
the true hook from p_i, after removing what no single cable can see, a rotation about
axis 1 and a shift along it (fitted once, on the compensated pass, by least squares:
phi = atan2(sum a x b, sum a . b) on the xy parts, t = mean(b_z - a_z); the same
transform is applied to both passes and reported with the truth's own axis-1 deviations
for comparison).

Everything the figures need is in the validation session (its configuration's `source`
holds the poses, the calibration's digest, anchor, cable zero and hook), so a certificate
recomputes them from the session alone (`evaluate_session`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station import session as session_store  # lazy (PEP 562): h5py when a session is read
from station.compensate.apply import compensate
from station.compensate.frames import Tool
from station.compensate.pose import forward_pose, with_tool
from station.compensate.targets import JOINT_COLUMNS, Targets
from station.config.session import SessionConfig
from station.errors import StationError
from station.identify.metrics import length_metrics
from station.model.calibration import Calibration
from station.model.envelope import farthest_point_indices
from station.model.kinematics import Geometry
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK
from station.model.terms.families import sensor_reading_mm
from station.plan.design import PlanSettings, candidate_pool, feasible
from station.robots import load_robot

SOURCE_KIND = "validation"
PASSES = ("compensated", "uncompensated")
REPEAT_POSES = 3
REPEAT_VISITS = 5
CANDIDATES_PER_POSE = 30
SEED_OFFSET = 104_729  # validation poses never share the calibration plan's random stream


@dataclass(frozen=True)
class ValidationPlan:
    """The poses of a validation run and what the figures need from the calibration.

    Session order: the compensated pass (n poses), its repeat visits (visit-major: visit
    v of repeat pose r is row n + v * 3 + r), then the same for the uncompensated pass.
    """

    intended_deg: np.ndarray  # (n, 6) q: the program's joint targets
    compensated_deg: np.ndarray  # (n, 6) q'
    repeat: tuple[int, ...]  # indices into the n poses
    visits: int
    anchor_mm: np.ndarray  # (3,) the calibration's
    cable_zero_mm: float
    hook_mm: np.ndarray  # (3,) the calibration's, DH frame 6
    robot: str
    calibration_digest: str
    calibration_values: np.ndarray | None = None  # (31,) the kinematics applied
    sensor_terms: dict[str, Any] | None = None  # the calibration's scale and exit terms

    @property
    def n_poses(self) -> int:
        return int(self.intended_deg.shape[0])

    @property
    def pass_size(self) -> int:
        return self.n_poses + len(self.repeat) * self.visits

    def rows(self, which: str) -> tuple[np.ndarray, np.ndarray]:
        """Plan rows of a pass: its n poses (n,) and its repeat visits (3, visits)."""
        start = PASSES.index(which) * self.pass_size
        first = start + np.arange(self.n_poses)
        visits = start + self.n_poses + np.arange(len(self.repeat) * self.visits)
        return first, visits.reshape(self.visits, len(self.repeat)).T

    def joints_deg(self) -> np.ndarray:
        """The session plan: both passes with their repeat visits."""
        parts = []
        for joints in (self.compensated_deg, self.intended_deg):
            parts += [joints, np.tile(joints[list(self.repeat)], (self.visits, 1))]
        return np.concatenate(parts)

    def intended_mm(self) -> np.ndarray:
        """p_i = FK_nominal(q_i) * hook (n, 3)."""
        nominal = with_tool(Geometry.nominal(load_robot(self.robot)), self.hook_mm)
        return forward_pose(np.radians(self.intended_deg), nominal).position_mm

    def expected_length_mm(self) -> np.ndarray:
        """|p_i - P0| + l0 (n,), as the sensor reads it: with the calibration's scale and
        exit-point terms, (1 + s) |p_i - P0| - u^T S u + l0 (`terms.families`)."""
        terms = self.sensor_terms or {}
        exit_t = terms.get("exit")
        return sensor_reading_mm(self.intended_mm() - self.anchor_mm,
                                 float(terms.get("scale") or 0.0),
                                 None if exit_t is None else np.asarray(exit_t, float),
                                 self.cable_zero_mm)

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": SOURCE_KIND,
            "calibration_digest": self.calibration_digest,
            "robot": self.robot,
            "intended_deg": self.intended_deg.tolist(),
            "compensated_deg": self.compensated_deg.tolist(),
            "repeat": list(self.repeat),
            "visits": self.visits,
            "anchor_mm": [float(v) for v in self.anchor_mm],
            "cable_zero_mm": float(self.cable_zero_mm),
            "hook_mm": [float(v) for v in self.hook_mm],
            "passes": list(PASSES),
            "calibration_values": None if self.calibration_values is None
            else [float(v) for v in self.calibration_values],
            "sensor_terms": self.sensor_terms,
        }

    @classmethod
    def from_json(cls, doc: Any, where: str) -> ValidationPlan:
        if not isinstance(doc, dict) or doc.get("kind") != SOURCE_KIND:
            raise StationError(f"{where}: not a validation session (no validation plan recorded)")
        try:
            plan = cls(
                intended_deg=np.array(doc["intended_deg"], float),
                compensated_deg=np.array(doc["compensated_deg"], float),
                repeat=tuple(int(i) for i in doc["repeat"]),
                visits=int(doc["visits"]),
                anchor_mm=np.array(doc["anchor_mm"], float),
                cable_zero_mm=float(doc["cable_zero_mm"]),
                hook_mm=np.array(doc["hook_mm"], float),
                robot=str(doc["robot"]),
                calibration_digest=str(doc["calibration_digest"]),
                calibration_values=None if doc.get("calibration_values") is None
                else np.array(doc["calibration_values"], float),
                sensor_terms=_sensor_terms(doc.get("sensor_terms")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise StationError(f"{where}: validation plan is malformed ({exc})") from None
        n = plan.n_poses
        if plan.intended_deg.shape != (n, 6) or plan.compensated_deg.shape != (n, 6) or not all(
            0 <= i < n for i in plan.repeat
        ):
            raise StationError(f"{where}: validation plan is malformed (inconsistent shapes)")
        return plan


def _sensor_terms(record: Any) -> dict[str, Any] | None:
    """A plan's recorded sensor terms, checked (None: none recorded)."""
    if record is None:
        return None
    scale, exit_t = float(record["scale"]), record.get("exit")
    if exit_t is not None and len(exit_t) != 5:
        raise ValueError("sensor_terms.exit must hold 5 numbers")
    return {"scale": scale, "exit": None if exit_t is None else [float(v) for v in exit_t]}


def choose_poses(
    calibration: Calibration, settings: PlanSettings, n: int, seed: int, digest: str
) -> ValidationPlan:
    """n fresh poses inside the calibration's envelope (none of its training poses) that
    compensate cleanly and stay feasible (workspace, cable range) when compensated."""
    if n < REPEAT_POSES:
        raise StationError(f"--n {n}: a validation needs at least {REPEAT_POSES} poses")
    rng = np.random.default_rng(seed + SEED_OFFSET)
    robot = calibration.layout.robot
    candidates = candidate_pool(settings, max(CANDIDATES_PER_POSE * n, 300), rng, robot)
    envelope = calibration.envelope
    scale = robot.joint_max_deg - robot.joint_min_deg
    if envelope is not None:
        candidates = candidates[envelope.contains(candidates) & (envelope.distance(candidates) > 0)]
        scale = envelope.scale_deg
    if candidates.shape[0] < n:
        raise StationError(
            f"only {candidates.shape[0]} random poses are inside the calibration's envelope; "
            f"--n {n} is too many for this calibration"
        )
    names = [f"v{k}" for k in range(candidates.shape[0])]
    text = [[repr(float(v)) for v in row] for row in candidates]
    targets = Targets("validation", "joints", names, JOINT_COLUMNS, text, joints_deg=candidates)
    hook = calibration.values[HOOK]
    result = compensate(calibration, targets, Tool.from_dh(hook, robot.tool0_rz_rad, "hook"))
    clean = np.array([s in ("ok", "outside_envelope") for s in result.status], bool)
    if envelope is not None:
        clean &= np.asarray(result.in_envelope, bool)
    ok = clean.copy()
    ok[clean] = feasible(result.corrected_deg[clean], settings, robot)[0]
    if ok.sum() < n:
        where = "inside the calibration's envelope" if envelope is not None else "feasible"
        raise StationError(
            f"only {int(ok.sum())} of {len(names)} random poses are {where} and compensate "
            f"cleanly; --n {n} is too many for this calibration"
        )
    spread = candidates[ok] / scale  # greedy farthest-point sampling from a random start
    pick = np.flatnonzero(ok)[farthest_point_indices(spread, n, int(rng.integers(len(spread))))]
    return ValidationPlan(
        intended_deg=np.round(candidates[pick], 6),
        compensated_deg=np.round(result.corrected_deg[pick], 6),
        repeat=tuple(range(REPEAT_POSES)),  # the first three farthest points: well apart
        visits=REPEAT_VISITS,
        anchor_mm=calibration.values[ANCHOR].copy(),
        cable_zero_mm=float(calibration.values[CABLE_ZERO]),
        hook_mm=hook.copy(),
        robot=calibration.robot,
        calibration_digest=digest,
        calibration_values=calibration.values.copy(),
        sensor_terms=None if calibration.terms is None
        else calibration.terms.sensor_terms(calibration.values),
    )


def repeatability(lengths_mm: np.ndarray) -> dict[str, float]:
    """ISO 9283-style RP along the cable of one pose's visits: mean(l) + 3 std(l)."""
    lengths = np.asarray(lengths_mm, float)
    lengths = lengths[np.isfinite(lengths)]
    if lengths.size < 2:
        return {"visits": int(lengths.size), "rp_mm": float("nan"), "spread_mm": float("nan")}
    deviation = np.abs(lengths - lengths.mean())
    return {
        "visits": int(lengths.size),
        "rp_mm": float(deviation.mean() + 3 * deviation.std(ddof=1)),
        "spread_mm": float(np.ptp(lengths)),
    }


def evaluate(plan: ValidationPlan, measured_mm: np.ndarray) -> dict[str, Any]:
    """The per-pass figures from the measured length of every plan row (NaN: missing)."""
    expected = plan.expected_length_mm()
    doc: dict[str, Any] = {"n_poses": plan.n_poses}
    per_pose: dict[str, list[float | None]] = {}
    for which in PASSES:
        first, visits = plan.rows(which)
        error = measured_mm[first] - expected
        found = np.isfinite(error)
        if not found.any():
            raise StationError(f"the validation session has no {which} pose")
        figures: dict[str, Any] = length_metrics(error[found])
        figures["n_measured"] = int(found.sum())
        repeats = [
            {"pose": int(plan.repeat[k]), **repeatability(measured_mm[visits[k]])}
            for k in range(len(plan.repeat))
        ]
        finite = [r["rp_mm"] for r in repeats if np.isfinite(r["rp_mm"])]
        figures["repeatability_mm"] = float(max(finite)) if finite else None
        figures["repeatability"] = [
            {**r, "rp_mm": r["rp_mm"] if np.isfinite(r["rp_mm"]) else None,
             "spread_mm": r["spread_mm"] if np.isfinite(r["spread_mm"]) else None}
            for r in repeats
        ]
        doc[which] = figures
        per_pose[which] = [None if not np.isfinite(e) else float(e) for e in error]
    doc["poses"] = [
        {"pose": k, "intended_deg": [float(v) for v in plan.intended_deg[k]],
         "compensated_deg": [float(v) for v in plan.compensated_deg[k]],
         "expected_mm": float(expected[k]),
         "error_uncompensated_mm": per_pose["uncompensated"][k],
         "error_compensated_mm": per_pose["compensated"][k]}
        for k in range(plan.n_poses)
    ]
    return doc


def session_measurements(session: Any, plan: ValidationPlan) -> np.ndarray:
    """Measured length (mm) of every plan row of a validation session, NaN where missing."""
    rows = 2 * plan.pass_size
    if session.plan_joints_deg.shape[0] != rows or not np.allclose(
        session.plan_joints_deg, plan.joints_deg(), atol=1e-9
    ):
        raise StationError(f"{session.path}: the session's plan is not its validation plan")
    measured = np.full(rows, np.nan)
    measured[session.poses.plan_index] = session.poses.length_mm
    return measured


def evaluate_session(path: str | Path) -> tuple[ValidationPlan, dict[str, Any]]:
    """The validation plan and figures recomputed from a validation session alone."""
    session = session_store.read_session(path)
    config = SessionConfig.from_json(session.config, str(path))
    plan = ValidationPlan.from_json(config.source, str(path))
    return plan, evaluate(plan, session_measurements(session, plan))


def truth_errors(truth: Any, plan: ValidationPlan) -> dict[str, Any]:
    """`truth_3d_mm`: true 3D hook error at the intended points per pass, after removing a
    rotation about axis 1 and a shift along it fitted on the compensated pass."""
    intended = plan.intended_mm()
    true = {
        "compensated": truth.hook_position_mm(plan.compensated_deg),
        "uncompensated": truth.hook_position_mm(plan.intended_deg),
    }
    a, b = true["compensated"], intended
    cross = np.sum(a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0])
    dot = np.sum(a[:, 0] * b[:, 0] + a[:, 1] * b[:, 1])
    phi = float(np.arctan2(cross, dot))
    shift = float(np.mean(b[:, 2] - a[:, 2]))
    c, s = np.cos(phi), np.sin(phi)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    doc: dict[str, Any] = {}
    for which in PASSES:
        aligned = true[which] @ rotation.T + np.array([0.0, 0.0, shift])
        distance = np.linalg.norm(aligned - intended, axis=1)
        doc[which] = length_metrics(distance)
    names = truth.layout.names
    deviation = truth.values - truth.nominal_values
    doc["removed"] = {
        "rotation_about_axis1_deg": float(np.degrees(phi)),
        "shift_along_axis1_mm": shift,
        "fitted_on": "compensated pass",
        "truth_theta1_deg": float(np.degrees(deviation[names.index("theta1")])),
        "truth_d1_mm": float(deviation[names.index("d1")]),
    }
    return doc


def format_report(doc: dict[str, Any]) -> list[str]:
    """The before/after table as lines for the console."""
    lines = [f"validation on {doc['n_poses']} fresh poses (measured - expected cable length, mm):",
             f"  {'':15s} {'RMSE':>8s} {'mean |e|':>9s} {'max':>8s} {'repeatability':>14s}"]
    for which in ("uncompensated", "compensated"):
        f = doc[which]
        rp = f["repeatability_mm"]
        lines.append(f"  {which:15s} {f['rmse_mm']:8.4f} {f['mean_abs_mm']:9.4f} "
                     f"{f['max_mm']:8.4f} {'n/a' if rp is None else f'{rp:.4f}':>14s}")
    truth = doc.get("truth_3d_mm")
    if truth:
        removed = truth["removed"]
        lines.append(
            f"  true 3D hook error (virtual cell; removed "
            f"{removed['rotation_about_axis1_deg']:+.4f} deg about axis 1, "
            f"{removed['shift_along_axis1_mm']:+.4f} mm along it): "
            f"uncompensated RMSE {truth['uncompensated']['rmse_mm']:.4f} mm, compensated "
            f"{truth['compensated']['rmse_mm']:.4f} mm")
    return lines
