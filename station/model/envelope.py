r"""The validity envelope of a calibration: the joint-space region its poses covered.

A calibration is a fit to the poses it saw; outside them nothing bounds its error (a
parameter the poses hardly determine may be far off, and only a wider pose shows it).
The envelope records the training poses and answers, for a new pose q (deg):

  - the scaled joint-space distance to the nearest training pose,
        distance(q) = min_i || (q - q_i) / s ||_2,
    with per-joint scale s_j = max(max_j - min_j, MIN_SCALE_DEG) (the training span, so
    a joint the poses swept widely tolerates more than one they held nearly fixed);
  - whether it is inside: every joint within the training range widened by
    MARGIN_FRACTION * s_j, and the distance no larger than `radius`, the largest
    nearest-neighbour distance among the training poses themselves (leave-one-out), i.e.
    no further from the data than the data's own widest gap.

Nearest neighbours come from direct pairwise distances, in blocks (a few thousand poses
at most; scipy's k-d tree would cost its import, half a second at the command line).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from station.errors import StationError

MIN_SCALE_DEG = 5.0  # a joint held fixed still gets this scale, deg
MARGIN_FRACTION = 0.05  # the per-joint range is widened by this fraction of the scale


@dataclass(frozen=True)
class Envelope:
    """Training poses (N, 6) deg, their per-joint range and scale, and the inside radius."""

    joints_deg: np.ndarray
    min_deg: np.ndarray
    max_deg: np.ndarray
    scale_deg: np.ndarray
    radius: float  # scaled distance (dimensionless)

    @classmethod
    def from_joints(cls, joints_deg: np.ndarray) -> Envelope:
        joints = np.atleast_2d(np.asarray(joints_deg, float))
        if joints.ndim != 2 or joints.shape[0] == 0:
            raise StationError("envelope: need at least one pose of joint angles")
        low, high = joints.min(axis=0), joints.max(axis=0)
        scale = np.maximum(high - low, MIN_SCALE_DEG)
        radius = 0.0
        if joints.shape[0] > 1:
            radius = float(np.max(_nearest_other(joints / scale)))
        return cls(joints, low, high, scale, radius)

    @property
    def n_poses(self) -> int:
        return int(self.joints_deg.shape[0])

    def _check(self, joints_deg: np.ndarray) -> np.ndarray:
        joints = np.atleast_2d(np.asarray(joints_deg, float))
        if joints.shape[-1] != self.joints_deg.shape[1]:
            raise StationError(
                f"envelope: poses have {joints.shape[-1]} joints, the envelope "
                f"{self.joints_deg.shape[1]}"
            )
        return joints

    def distance(self, joints_deg: np.ndarray) -> np.ndarray:
        """Scaled joint-space distance (N,) of each pose to the nearest training pose."""
        joints = self._check(joints_deg)
        return _nearest(joints / self.scale_deg, self.joints_deg / self.scale_deg)

    def within_range(self, joints_deg: np.ndarray) -> np.ndarray:
        """(N,) bool: every joint within the training range plus the margin."""
        joints = self._check(joints_deg)
        margin = MARGIN_FRACTION * self.scale_deg
        return np.all((joints >= self.min_deg - margin) & (joints <= self.max_deg + margin), axis=1)

    def contains(self, joints_deg: np.ndarray) -> np.ndarray:
        """(N,) bool: inside the range and no further from the data than its widest gap."""
        joints = self._check(joints_deg)
        # A tiny slack so the training poses and their rounded copies are always inside.
        return self.within_range(joints) & (self.distance(joints) <= self.radius * (1 + 1e-9))

    def to_json(self) -> dict[str, Any]:
        return {
            "n_poses": self.n_poses,
            "min_deg": [float(v) for v in self.min_deg],
            "max_deg": [float(v) for v in self.max_deg],
            "scale_deg": [float(v) for v in self.scale_deg],
            "margin_fraction": MARGIN_FRACTION,
            "radius": float(self.radius),
            "joints_deg": [[float(v) for v in row] for row in self.joints_deg],
        }

    @classmethod
    def from_json(cls, doc: Any) -> Envelope:
        """Rebuild from `to_json()`; StationError if the record is malformed."""
        try:
            joints = np.array(doc["joints_deg"], float)
            envelope = cls(
                joints_deg=joints,
                min_deg=np.array(doc["min_deg"], float),
                max_deg=np.array(doc["max_deg"], float),
                scale_deg=np.array(doc["scale_deg"], float),
                radius=float(doc["radius"]),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise StationError(f"envelope record is malformed ({exc})") from None
        n_joints = joints.shape[1] if joints.ndim == 2 else -1
        shapes_ok = joints.ndim == 2 and joints.shape[0] > 0 and all(
            a.shape == (n_joints,)
            for a in (envelope.min_deg, envelope.max_deg, envelope.scale_deg)
        )
        if not shapes_ok or not np.all(envelope.scale_deg > 0):
            raise StationError("envelope record is malformed (inconsistent shapes or scales)")
        return envelope


def _nearest(points: np.ndarray, reference: np.ndarray, block: int = 256) -> np.ndarray:
    """Distance (M,) of each of `points` to its nearest point of `reference`, in blocks."""
    out = np.empty(points.shape[0])
    for first in range(0, points.shape[0], block):
        rows = points[first : first + block]
        d2 = np.sum((rows[:, None, :] - reference[None, :, :]) ** 2, axis=2)
        out[first : first + rows.shape[0]] = np.sqrt(np.min(d2, axis=1))
    return out


def _nearest_other(points: np.ndarray, block: int = 256) -> np.ndarray:
    """Distance (N,) of each point to its nearest other point, pairwise in blocks."""
    out = np.empty(points.shape[0])
    for first in range(0, points.shape[0], block):
        rows = points[first : first + block]
        d = np.sqrt(np.sum((rows[:, None, :] - points[None, :, :]) ** 2, axis=2))
        d[np.arange(rows.shape[0]), np.arange(first, first + rows.shape[0])] = np.inf
        out[first : first + rows.shape[0]] = np.min(d, axis=1)
    return out


def farthest_point_indices(points: np.ndarray, n: int, first: int) -> np.ndarray:
    """Indices of n of `points` (M, d) spread by greedy farthest-point sampling from index
    `first`: each next point is the one farthest from all chosen so far."""
    chosen = [int(first)]
    distance = np.linalg.norm(points - points[chosen[0]], axis=1)
    for _ in range(n - 1):
        chosen.append(int(np.argmax(distance)))
        distance = np.minimum(distance, np.linalg.norm(points - points[chosen[-1]], axis=1))
    return np.array(chosen)
