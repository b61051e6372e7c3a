"""The plan step: the cell's D-optimal plan (or the poses of a file), with reference visits
when asked, and the predicted error of the calibration it will give.

`PlanRequest` is every option `station plan` offers; the TUI's setup asks for the same
object with the plan size it was given, and `station run` with its own, so the poses a
cell is measured at do not depend on the front end that asked:

    planned = cell_plan(cell, PlanRequest(n_poses=120, seed=0, reference_every=20))
    planned.joints_deg  # (P, 6) targets in visiting order, the reference visits included
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from station.config.cell import CellConfig
from station.errors import StationError
from station.identify.prior import GeometrySigma
from station.plan.design import (
    Plan,
    PlanProgress,
    PlanSettings,
    check_plan_clearance,
    make_plan,
    read_plan,
)
from station.plan.reference import with_reference_visits
from station.plan.uncertainty import length_sigma_mm as cell_sigma
from station.plan.uncertainty import (
    predicted_position_sigma_mm,
    readout_sigma_mm,
    workspace_poses,
)

BASE_PARAMETERS = 25  # a plan needs more poses than the base set's parameters
MAX_TARGET_POSES = 480
TARGET_MARGIN = 0.5  # refused at once below this fraction of the 1/sqrt(n) extrapolation


@dataclass(frozen=True)
class PlanRequest:
    """What to plan. None: the cell's value ([geometry], the robot, the pool default).
    target_mm: the fewest poses (from n_poses up) whose predicted aligned 3D error is at
    most this; predict: compute that prediction for the plan made (`Planned.prediction`)."""

    n_poses: int = 120
    seed: int = 0
    pool_size: int | None = None
    robot: str | None = None
    anchor_mm: tuple[float, float, float] | None = None
    hook_mm: tuple[float, float, float] | None = None
    cable_range_mm: tuple[float, float] | None = None
    reference_every: int | None = None  # visit the first pose again after every N poses
    target_mm: float | None = None
    length_sigma_mm: float | None = None  # one pose's cable noise for the prediction
    predict: bool = False
    compare_random: bool = True  # also the condition number of a random plan (seconds)

    def __post_init__(self) -> None:
        """Bad values are refused before any planning starts."""
        if self.reference_every is not None and self.reference_every < 1:
            raise StationError(f"--reference-every {self.reference_every}: must be at least 1")
        if self.target_mm is not None and not self.target_mm > 0:
            raise StationError(f"--target-mm {self.target_mm:g} must be > 0")
        if self.length_sigma_mm is not None and not self.length_sigma_mm > 0:
            raise StationError(f"--length-sigma-mm {self.length_sigma_mm:g} must be > 0")

    def settings(self, cell: CellConfig) -> PlanSettings:
        """The `station.plan.design.PlanSettings` of the cell with this request's values."""
        settings = cell.plan_settings(n=self.n_poses, seed=self.seed)
        changes = {name: value for name, value in (
            ("pool_size", self.pool_size), ("robot", self.robot), ("anchor_mm", self.anchor_mm),
            ("hook_mm", self.hook_mm), ("cable_range_mm", self.cable_range_mm))
            if value is not None}
        return dataclasses.replace(settings, **changes)


class Prediction:
    """The predicted aligned 3D error of a plan's poses at the cell's noise and prior
    (`station.plan.uncertainty`). length_sigma_mm None: the cell's [sim] sensor noise over
    [collect] n_samples and its flange resolution (`source` says which)."""

    def __init__(self, cell: CellConfig, settings: PlanSettings,
                 length_sigma_mm: float | None) -> None:
        self.settings = settings
        self.source = "given"
        if length_sigma_mm is None:
            s = cell.sim
            length_sigma_mm = cell_sigma(s.length_noise_mm, cell.collect.n_samples,
                                         s.flange_resolution_mm)
            self.source = (f"{s.length_noise_mm:g} mm sensor noise over "
                           f"{cell.collect.n_samples} samples, {s.flange_resolution_mm:g} mm "
                           f"flange resolution")
        self.length_sigma_mm = float(length_sigma_mm)
        self.readout_mm = readout_sigma_mm(cell.sim.flange_resolution_mm)
        self.geometry = GeometrySigma.from_geometry(cell.geometry)
        self.workspace = workspace_poses(settings)

    def sigma_mm(self, joints_deg: np.ndarray) -> float:
        """RMS over the reachable workspace of the predicted aligned 3D error, mm."""
        return predicted_position_sigma_mm(joints_deg, self.settings,
                                           length_sigma=self.length_sigma_mm,
                                           geometry_sigma=self.geometry,
                                           workspace_deg=self.workspace,
                                           readout_sigma=self.readout_mm)


@dataclass(frozen=True)
class Planned:
    """The plan step's answer: the D-optimal `Plan` (None for poses taken from a file),
    the joint targets to measure in visiting order (deg, reference visits included), the
    settings they were planned with, and the prediction when asked."""

    plan: Plan | None
    joints_deg: np.ndarray
    settings: PlanSettings
    prediction: Prediction | None = None

    @property
    def predicted_mm(self) -> float | None:
        """The prediction for the plan's own poses (without the reference visits)."""
        if self.prediction is None:
            return None
        poses = self.joints_deg if self.plan is None else self.plan.joints_deg
        return self.prediction.sigma_mm(poses)


def with_references(joints_deg: np.ndarray, every: int | None,
                    settings: PlanSettings) -> np.ndarray:
    """The targets with a visit of the first pose after every `every` poses and at the
    end (`station.plan.reference`); unchanged for None."""
    if every is None:
        return joints_deg
    return with_reference_visits(joints_deg, every, settings)


def cell_plan(cell: CellConfig, request: PlanRequest, *,
              progress: PlanProgress | None = None) -> Planned:
    """The plan step: the D-optimal plan for the cell (seconds of CPU; with `target_mm`,
    one plan per size the bisection tries), ordered for the least motion time, then the
    reference visits. progress(stage, text): told as each stage of a plan starts
    (`station.plan.design.PLAN_STAGES`)."""
    settings = request.settings(cell)
    prediction = None
    if request.predict or request.target_mm is not None:
        prediction = Prediction(cell, settings, request.length_sigma_mm)
    if request.target_mm is not None:
        plan = plan_for_target(settings, prediction, request.target_mm, progress=progress)
    else:
        plan = make_plan(settings, compare_random=request.compare_random, progress=progress)
    joints = with_references(plan.joints_deg, request.reference_every, settings)  # after ordering
    return Planned(plan, joints, settings, prediction)


def plan_from_file(cell: CellConfig, path: Path, request: PlanRequest = PlanRequest(), *,
                   check_clearance: bool = True) -> Planned:
    """The poses of a plan or RobotCali CSV or a session, measured in their own order
    (with reference visits when asked): refused, naming the pose, when a pose or a move
    between two brings the cable closer to a link than [workspace] cable_clearance_mm
    (unless check_clearance is False: a resumed session's plan, checked when it began)."""
    settings = request.settings(cell)
    joints = with_references(read_plan(path, settings.robot), request.reference_every, settings)
    if check_clearance:
        check_plan_clearance(joints, settings, str(path))
    prediction = Prediction(cell, settings, request.length_sigma_mm) if request.predict else None
    return Planned(None, joints, settings, prediction)


def plan_for_target(settings: PlanSettings, prediction: Prediction, target_mm: float, *,
                    progress: PlanProgress | None = None) -> Plan:
    """The plan of the fewest poses whose prediction meets `target_mm` (bisection over n
    from settings.n; the prediction falls with n). progress: each plan's stages
    (`cell_plan`)."""
    plans: dict[int, Plan] = {}

    def meets(n: int) -> bool:
        plans[n] = make_plan(dataclasses.replace(settings, n=n,
                                                 pool_size=max(settings.pool_size, 4 * n)),
                             progress=progress)
        return prediction.sigma_mm(plans[n].joints_deg) <= target_mm

    low, high = BASE_PARAMETERS, max(settings.n, BASE_PARAMETERS + 1)
    met = meets(high)
    if not met:
        first = prediction.sigma_mm(plans[high].joints_deg)
        # the error falls no faster than 1/sqrt(n): a target far below what the most poses
        # could reach at that rate is refused now, not after every plan up to them
        floor = first * math.sqrt(high / MAX_TARGET_POSES)
        if target_mm < TARGET_MARGIN * floor:
            raise StationError(
                f"--target-mm {target_mm:g}: {high} poses predict {first:.4f} mm, so even "
                f"{MAX_TARGET_POSES} poses (the most a plan for a target has) predict about "
                f"{floor:.4f} mm or more; lower the cable noise or accept a larger error")
    while not met:
        if high >= MAX_TARGET_POSES:
            raise StationError(
                f"--target-mm {target_mm:g}: even {high} poses predict "
                f"{prediction.sigma_mm(plans[high].joints_deg):.4f} mm; lower the cable noise "
                f"or accept a larger error")
        low, high = high, min(2 * high, MAX_TARGET_POSES)
        met = meets(high)
    while high - low > 1:
        middle = (low + high) // 2
        if meets(middle):
            high = middle
        else:
            low = middle
    return plans[high]
