r"""Does the cable keep clear of the robot? Link capsules against the anchor-to-hook segment.

The drawstring runs straight from the anchor P0 to the hook p(q). Each link is outlined
by capsules (the robot file's [[capsules]]: a segment A..B in a link's DH frame and a
radius r). At a pose the clearance to a capsule is

    c = dist([P0, p(q)], [T_k(q) A, T_k(q) B]) - r

the distance between the two segments (closest points with both parameters clamped to
[0, 1]: Ericson, "Real-Time Collision Detection", 2005, sec. 5.1.9) less the radius. A
pose is admitted when c >= the cell's clearance for every capsule; a move, when every
point sampled along its joint path (a straight segment in joint space, at most
`step_deg` apart on the axis that travels furthest, see `station.plan.motion`) is.

The frames T_k are the nominal DH chain: T_0 = I, T_k = T_{k-1} Rz(theta_k + q_k)
Tz(d_k) Tx(a_k) Rx(alpha_k). A calibration changes them by well under a millimetre, far
inside any clearance worth asking for.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from station.robots import Robot

STEP_DEG = 2.0  # sampling of a move's joint path for the check
CHUNK_POSES = 4096


def link_frames(robot: Robot, joints_deg: np.ndarray) -> np.ndarray:
    """Nominal DH frames T_0..T_6 of N poses, component-major: (7, 4, 3, N) holding the
    x, y, z axes and the origin of each frame (so each step is elementwise arithmetic)."""
    q = np.radians(np.atleast_2d(np.asarray(joints_deg, float)))
    n = q.shape[0]
    frames = np.zeros((7, 4, 3, n))
    for k in range(3):
        frames[0, k, k] = 1.0
    ca, sa = np.cos(robot.alpha_rad), np.sin(robot.alpha_rad)
    for i in range(6):
        theta = q[:, i] + robot.theta_offset_rad[i]
        ct, st = np.cos(theta), np.sin(theta)
        x0, y0, z0, o0 = frames[i]
        x = ct * x0 + st * y0  # Rz(theta) turns the x and y axes
        y_turned = ct * y0 - st * x0
        frames[i + 1, 0] = x
        frames[i + 1, 1] = ca[i] * y_turned + sa[i] * z0  # then Rx(alpha)
        frames[i + 1, 2] = ca[i] * z0 - sa[i] * y_turned
        frames[i + 1, 3] = o0 + robot.d_mm[i] * z0 + robot.a_mm[i] * x
    return frames


def _point(frame: np.ndarray, local_mm: np.ndarray) -> np.ndarray:
    """A point given in a frame (4, 3, N), in the base frame: (3, N)."""
    return local_mm[0] * frame[0] + local_mm[1] * frame[1] + local_mm[2] * frame[2] + frame[3]


def segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray
                     ) -> np.ndarray:
    """Distance between segments [p0, p1] and [q0, q1], broadcast over leading axes (..., 3)
    (Ericson 2005, ClosestPtSegmentSegment, with degenerate segments as points)."""
    ends = np.broadcast_arrays(*(np.asarray(v, float) for v in (p0, p1, q0, q1)))
    return _segment_distance(*(np.moveaxis(v, -1, 0) for v in ends))


def _dot(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return u[0] * v[0] + u[1] * v[1] + u[2] * v[2]


def _segment_distance(p0: np.ndarray, p1: np.ndarray, q0: np.ndarray, q1: np.ndarray
                      ) -> np.ndarray:
    """`segment_distance` on component-major arrays (3, ...)."""
    d1, d2, r = p1 - p0, q1 - q0, p0 - q0
    a, e, b, c, f = _dot(d1, d1), _dot(d2, d2), _dot(d1, d2), _dot(d1, r), _dot(d2, r)
    tiny = 1e-12
    point_p, point_q = a <= tiny, e <= tiny
    safe_a, safe_e = np.where(point_p, 1.0, a), np.where(point_q, 1.0, e)
    denom = a * e - b * b
    s = np.where(denom > tiny * np.maximum(a * e, tiny),
                 np.clip((b * f - c * e) / np.where(denom > 0, denom, 1.0), 0.0, 1.0), 0.0)
    t = (b * s + f) / safe_e
    s = np.where(t < 0.0, np.clip(-c / safe_a, 0.0, 1.0),
                 np.where(t > 1.0, np.clip((b - c) / safe_a, 0.0, 1.0), s))
    t = np.clip(t, 0.0, 1.0)
    # a segment that is a point: the other segment's closest point to it
    s = np.where(point_q, np.clip(-c / safe_a, 0.0, 1.0), s)
    t = np.where(point_q, 0.0, t)
    s = np.where(point_p, 0.0, s)
    t = np.where(point_p, np.clip(f / safe_e, 0.0, 1.0), t)
    t = np.where(point_p & point_q, 0.0, t)
    gap = (p0 + s * d1) - (q0 + t * d2)
    return np.sqrt(_dot(gap, gap))


def clearances_mm(robot: Robot, joints_deg: np.ndarray, anchor_mm, hook_mm) -> np.ndarray:
    """Clearance of the cable to each capsule at each pose, (N, n_capsules), mm."""
    q = np.atleast_2d(np.asarray(joints_deg, float))
    out = np.empty((q.shape[0], len(robot.capsules)))
    anchor = np.asarray(anchor_mm, float)[:, None]
    hook_local = np.asarray(hook_mm, float)
    for first in range(0, q.shape[0], CHUNK_POSES):  # chunks keep the frames in cache
        block = slice(first, first + CHUNK_POSES)
        frames = link_frames(robot, q[block])
        hook = _point(frames[6], hook_local)
        for k, capsule in enumerate(robot.capsules):
            frame = frames[capsule.link]
            start, end = _point(frame, capsule.start_mm), _point(frame, capsule.end_mm)
            out[block, k] = _segment_distance(anchor, hook, start, end) - capsule.radius_mm
    return out


@dataclass(frozen=True)
class ClearanceCheck:
    """Where the cable comes closest to the links, per pose or per move."""

    ok: np.ndarray  # (N,) bool
    min_clearance_mm: np.ndarray  # (N,)
    capsule: np.ndarray  # (N,) index of the closest capsule
    required_mm: float

    def reason(self, robot: Robot, i: int) -> str:
        """Why item i fails ("" if it does not)."""
        if self.ok[i]:
            return ""
        capsule = robot.capsules[int(self.capsule[i])]
        link = f"the {capsule.name} (link {capsule.link})"
        gap = float(self.min_clearance_mm[i])
        if gap < 0:  # the segment enters the capsule
            return (f"the cable passes through {link}, {-gap:.0f} mm inside its surface "
                    f"(the clearance is {self.required_mm:g} mm)")
        return (f"the cable passes {gap:.0f} mm from {link}, less than the "
                f"{self.required_mm:g} mm clearance")


def check_poses(robot: Robot, joints_deg: np.ndarray, anchor_mm, hook_mm,
                clearance_mm: float) -> ClearanceCheck:
    """The clearance of each pose (module docstring)."""
    q = np.atleast_2d(np.asarray(joints_deg, float))
    if not robot.capsules:
        n = q.shape[0]
        return ClearanceCheck(np.ones(n, bool), np.full(n, np.inf), np.zeros(n, int),
                              clearance_mm)
    c = clearances_mm(robot, q, anchor_mm, hook_mm)
    worst = np.argmin(c, axis=1)
    low = c[np.arange(c.shape[0]), worst]
    return ClearanceCheck(low >= clearance_mm, low, worst, clearance_mm)


def move_samples(from_deg: np.ndarray, to_deg: np.ndarray, step_deg: float = STEP_DEG
                 ) -> tuple[np.ndarray, np.ndarray]:
    """Joint-path points of M moves (from, to: (M, 6)) at most step_deg apart, the ends
    excluded: (points (K, 6), owning move (K,))."""
    a, b = np.atleast_2d(from_deg), np.atleast_2d(to_deg)
    travel = np.max(np.abs(b - a), axis=1)
    counts = np.maximum(1, np.ceil(travel / step_deg).astype(int))  # segments per move
    owner = np.repeat(np.arange(a.shape[0]), counts - 1)
    if owner.size == 0:
        return np.empty((0, 6)), owner
    starts = np.cumsum(counts - 1) - (counts - 1)
    k = np.arange(owner.size) - starts[owner] + 1
    u = (k / counts[owner])[:, None]
    return a[owner] + u * (b[owner] - a[owner]), owner


def check_moves(robot: Robot, from_deg: np.ndarray, to_deg: np.ndarray, anchor_mm, hook_mm,
                clearance_mm: float, step_deg: float = STEP_DEG) -> ClearanceCheck:
    """The least clearance along each move's joint path (ends included)."""
    a, b = np.atleast_2d(from_deg), np.atleast_2d(to_deg)
    m = a.shape[0]
    ends = check_poses(robot, np.vstack([a, b]), anchor_mm, hook_mm, clearance_mm)
    low = np.minimum(ends.min_clearance_mm[:m], ends.min_clearance_mm[m:])
    which = np.where(ends.min_clearance_mm[:m] <= ends.min_clearance_mm[m:],
                     ends.capsule[:m], ends.capsule[m:])
    points, owner = move_samples(a, b, step_deg)
    if owner.size:
        inner = check_poses(robot, points, anchor_mm, hook_mm, clearance_mm)
        # the least clearance of each move's points: the first of each owner, sorted
        order = np.lexsort((inner.min_clearance_mm, owner))
        first = order[np.r_[True, owner[order][1:] != owner[order][:-1]]]
        inner_low = np.full(m, np.inf)
        inner_which = np.zeros(m, int)
        inner_low[owner[first]] = inner.min_clearance_mm[first]
        inner_which[owner[first]] = inner.capsule[first]
        better = inner_low < low
        low = np.where(better, inner_low, low)
        which = np.where(better, inner_which, which)
    return ClearanceCheck(low >= clearance_mm, low, which, clearance_mm)
