"""One pose's readings: the samples, settling, the robust mean and the pose's checks.

Steps 2 to 4 of the procedure (`station.collect.procedure`) as pure functions and small
state: a `SettleDetector` says when the readings have settled; `check_samples` reduces
the good samples to the pose's values and spreads (`robust_mean`) and lists why the pose
cannot be accepted (`PoseCheck`); `make_record` turns an accepted pose into the session's
`PoseRecord`.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from station.collect.settings import CollectSettings
from station.session.record import PoseRecord
from station.session.schema import PoseFlag


@dataclass(frozen=True)
class Sample:
    """One paired reading: length, then joints. time_s is the length's monotonic time."""

    time_s: float
    length_mm: float
    joints_deg: np.ndarray
    cartesian_mm: np.ndarray | None
    joints_time_s: float
    faulted: bool = False
    fault: str = ""


# -- pure logic ------------------------------------------------------------------------------

def robust_mean(values: np.ndarray, method: str = "trimmed", trim_fraction: float = 0.1
                ) -> tuple[np.ndarray | float, np.ndarray | float]:
    """Robust centre and standard deviation (ddof 1, of all values) along axis 0.

    median: the median. trimmed: the mean after cutting `trim_fraction` of the values from
    each end (per column), which keeps most of the mean's efficiency and drops spikes.
    """
    v = np.asarray(values, float)
    if v.shape[0] == 0:
        raise ValueError("robust_mean of no values")
    std = v.std(axis=0, ddof=1) if v.shape[0] > 1 else np.zeros(v.shape[1:])
    if method == "median":
        centre = np.median(v, axis=0)
    else:
        cut = int(math.floor(trim_fraction * v.shape[0]))
        ordered = np.sort(v, axis=0)
        centre = ordered[cut : v.shape[0] - cut].mean(axis=0)
    if v.ndim == 1:
        return float(centre), float(std)
    return centre, std


class SettleDetector:
    """Decides when readings are stable (see the module docstring, step 2)."""

    def __init__(self, settings: CollectSettings) -> None:
        self.settings = settings
        self.window: deque[Sample] = deque()
        self.readings = 0
        self.faulted = 0

    def add(self, sample: Sample) -> bool:
        """Add one reading; True when the window is full and stable."""
        self.readings += 1
        if sample.faulted:
            self.faulted += 1
            return False
        s, w = self.settings, self.window
        w.append(sample)
        # drop the oldest reading while the rest still spans the window with enough readings
        while len(w) > s.settle_min_readings and w[1].time_s <= sample.time_s - s.settle_window_s:
            w.popleft()
        return self.stable()

    def stable(self) -> bool:
        s, w = self.settings, self.window
        if len(w) < s.settle_min_readings or w[-1].time_s - w[0].time_s < s.settle_window_s:
            return False
        length_std, joint_ptp = self.figures()
        return length_std <= s.settle_length_std_mm and joint_ptp <= s.settle_joint_ptp_deg

    def figures(self) -> tuple[float, float]:
        """(length std, largest joint peak-to-peak) over the current window."""
        if len(self.window) < 2:
            return math.inf, math.inf
        lengths = np.array([r.length_mm for r in self.window])
        joints = np.array([r.joints_deg for r in self.window])
        return float(lengths.std(ddof=1)), float(np.max(np.ptp(joints, axis=0)))


@dataclass(frozen=True)
class PoseCheck:
    """Outcome of step 4. `reasons`: hard failures; `warnings`: may be overridden;
    `off_target`: one of the reasons is that the robot stands away from the target (so
    measuring there again cannot help: it must be moved first)."""

    reasons: tuple[str, ...]
    warnings: tuple[str, ...]
    length_mm: float
    length_spread_mm: float
    joints_deg: np.ndarray
    joints_spread_deg: np.ndarray
    joint_ptp_deg: float
    cartesian_mm: np.ndarray | None
    cartesian_spread_mm: np.ndarray | None
    off_target: bool = False

    @property
    def problems(self) -> tuple[str, ...]:
        """Every problem found, the hard ones first."""
        return self.reasons + self.warnings

    @property
    def ok(self) -> bool:
        return not self.reasons and not self.warnings

    @property
    def overridable(self) -> bool:
        return not self.reasons


def check_samples(samples: Sequence[Sample], target_deg: np.ndarray, settings: CollectSettings,
                  target_tolerance_deg: float | None) -> PoseCheck:
    """Robust means, spreads and the checks of step 4 on the good samples of one pose."""
    s = settings
    reasons: list[str] = []
    warnings: list[str] = []
    nan6 = np.full(6, np.nan)
    if len(samples) < s.min_samples:
        reasons.append(f"only {len(samples)} good samples (need {s.min_samples})")
    if not samples:
        return PoseCheck(tuple(reasons), (), math.nan, math.nan, nan6, nan6, math.nan, None, None)
    lengths = np.array([r.length_mm for r in samples])
    joints = np.array([r.joints_deg for r in samples])
    length, spread = robust_mean(lengths, s.robust, s.trim_fraction)
    q, q_spread = robust_mean(joints, s.robust, s.trim_fraction)
    ptp = np.ptp(joints, axis=0)
    carts = [r.cartesian_mm for r in samples]
    cart = cart_spread = None
    if all(c is not None for c in carts):
        cart, cart_spread = robust_mean(np.array(carts), s.robust, s.trim_fraction)
    if float(np.max(ptp)) > s.max_joint_ptp_deg:
        axis = int(np.argmax(ptp))
        reasons.append(
            f"robot moved during sampling (q{axis + 1} changed by {ptp[axis]:.3f} deg, "
            f"limit {s.max_joint_ptp_deg:g})"
        )
    off_target = False
    if target_tolerance_deg is not None:
        error = np.abs(np.asarray(q) - target_deg)
        off_target = float(np.max(error)) > target_tolerance_deg
        if off_target:
            axis = int(np.argmax(error))
            reasons.append(
                f"robot not at the target (q{axis + 1} off by {error[axis]:.3f} deg, "
                f"limit {target_tolerance_deg:g})"
            )
    low, high = s.cable_range_mm
    if not low <= length <= high:
        reasons.append(f"length {length:.3f} mm outside the cable range {low:g}..{high:g} mm")
    if spread > s.max_length_spread_mm:
        warnings.append(f"length spread {spread:.4f} mm > {s.max_length_spread_mm:g} mm")
    return PoseCheck(tuple(reasons), tuple(warnings), float(length), float(spread),
                     np.asarray(q), np.asarray(q_spread), float(np.max(ptp)), cart, cart_spread,
                     off_target)


def make_record(plan_index: int, samples: Sequence[Sample], check: PoseCheck, flags: int,
                wall_offset_s: float) -> PoseRecord:
    """The PoseRecord of an accepted pose: its means, spreads and every raw sample."""
    times = np.array([r.time_s for r in samples]) + wall_offset_s
    if check.cartesian_mm is None:
        flags |= PoseFlag.NO_CARTESIAN
    return PoseRecord(
        plan_index=int(plan_index),
        t_start_s=float(times[0]),
        t_end_s=float(times[-1]),
        joints_deg=np.asarray(check.joints_deg, float),
        joints_spread_deg=np.asarray(check.joints_spread_deg, float),
        cartesian_mm=None if check.cartesian_mm is None else np.asarray(check.cartesian_mm, float),
        cartesian_spread_mm=None if check.cartesian_spread_mm is None
        else np.asarray(check.cartesian_spread_mm, float),
        length_mm=check.length_mm,
        length_spread_mm=check.length_spread_mm,
        n_samples=len(samples),
        flags=int(flags),
        raw_time_s=times,
        raw_length_mm=np.array([r.length_mm for r in samples]),
        raw_joints_deg=np.array([r.joints_deg for r in samples]),
    )
