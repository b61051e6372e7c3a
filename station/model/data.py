"""Pose data as the identification sees it, and the RobotCali CSV layout.

A pose is six joint angles (deg), optionally the controller-reported flange position in
the base frame (mm), and the drawstring cable length (mm). The CSV layout is RobotCali's:
header `x,y,z,q1,q2,q3,q4,q5,q6,L`; `x,y,z` may be left out (then only the `joints` model
applies). Every problem with a file is a `StationError` naming the file, row and column.
Loading a file by its type (CSV or session) is `station.session.pose_files.load_poses`.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from station.errors import StationError
from station.inputs.numbers import finite_number
from station.inputs.poses import check_joint_limits

CSV_COLUMNS = ("x", "y", "z", "q1", "q2", "q3", "q4", "q5", "q6", "L")
JOINT_COLUMNS = CSV_COLUMNS[3:9]
CARTESIAN_COLUMNS = CSV_COLUMNS[0:3]


@dataclass(frozen=True)
class PoseData:
    """N measured poses.

    joints_deg: (N, 6) joint angles, deg.
    length_mm: (N,) cable lengths, mm.
    cartesian_mm: (N, 3) controller-reported flange position in the base frame, mm, or
        None when the source has none.
    source: where the poses came from (a path), for messages and provenance.
    time_s: (N,) mid-time of each pose, s since the epoch (NaN unknown), or None.
    reference: (N,) bool, the reference-pose visits (`station plan --reference-every`), or
        None when the source marks none. Both feed the drift fit of the cable zero.
    source_sha256: SHA-256 of the file the poses were read from ("" when not from a file,
        or not known): a calibration names the data it was identified from by it.
    approach: (N, 6) +-1, the direction each joint last moved in towards the pose (the
        backlash term, `station.model.terms`), or None: not decided yet.
    weight: (N,) each pose's relative weight, sigma_ref^2 / sigma_i^2 (a flying reading
        taken at speed scatters more: `station.model.flight_timing.reading_weights`), or None:
        all alike.
    speed_deg_s, accel_deg_s2: (N, 6) each joint's speed and acceleration as the pose was
        read, or None: read at rest (a flying reading in motion: its joints' inertia bends
        them, `station.model.terms`).
    """

    joints_deg: np.ndarray
    length_mm: np.ndarray
    cartesian_mm: np.ndarray | None = None
    source: str = ""
    time_s: np.ndarray | None = None
    reference: np.ndarray | None = None
    source_sha256: str = ""
    approach: np.ndarray | None = None
    weight: np.ndarray | None = None
    speed_deg_s: np.ndarray | None = None
    accel_deg_s2: np.ndarray | None = None

    @property
    def n_poses(self) -> int:
        return int(self.length_mm.shape[0])

    def subset(self, rows: np.ndarray) -> PoseData:
        """The poses at `rows` (indices or a boolean mask), same source."""
        cart = None if self.cartesian_mm is None else self.cartesian_mm[rows]
        time_s = None if self.time_s is None else self.time_s[rows]
        reference = None if self.reference is None else self.reference[rows]
        approach = None if self.approach is None else self.approach[rows]
        weight = None if self.weight is None else self.weight[rows]
        speed = None if self.speed_deg_s is None else self.speed_deg_s[rows]
        accel = None if self.accel_deg_s2 is None else self.accel_deg_s2[rows]
        return PoseData(self.joints_deg[rows], self.length_mm[rows], cart, self.source,
                        time_s, reference, source_sha256=self.source_sha256, approach=approach,
                        weight=weight, speed_deg_s=speed, accel_deg_s2=accel)


def read_csv(path: str | Path) -> PoseData:
    """Read and validate a RobotCali-layout CSV (see module docstring)."""
    path = Path(path)
    if not path.is_file():
        raise StationError(f"{path}: {'is a folder' if path.is_dir() else 'no such file'}, "
                           f"expected a CSV of poses")
    try:
        with path.open(newline="", encoding="utf-8") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError) as exc:
        raise StationError(f"{path}: cannot read as a CSV text file ({exc})") from None
    if not rows:
        raise StationError(f"{path}: empty file, expected header {','.join(CSV_COLUMNS)}")
    header = [name.strip() for name in rows[0]]
    required = (*JOINT_COLUMNS, "L")
    missing = [name for name in required if name not in header]
    if missing:
        raise StationError(
            f"{path}: missing column(s) {','.join(missing)}; expected header "
            f"{','.join(CSV_COLUMNS)} (x,y,z optional)"
        )
    has_cartesian = all(name in header for name in CARTESIAN_COLUMNS)
    wanted = (*CARTESIAN_COLUMNS, *JOINT_COLUMNS, "L") if has_cartesian else required
    index = [header.index(name) for name in wanted]
    values = np.empty((len(rows) - 1, len(wanted)))
    for row_number, row in enumerate(rows[1:], start=2):
        if len(row) < len(header):
            raise StationError(
                f"{path}: line {row_number} has {len(row)} fields, expected {len(header)}"
            )
        for k, column in enumerate(index):
            values[row_number - 2, k] = finite_number(
                row[column].strip(), f"{path}: line {row_number}, column {wanted[k]}"
            )
    data = PoseData(
        joints_deg=values[:, -7:-1],
        length_mm=values[:, -1],
        cartesian_mm=values[:, :3] if has_cartesian else None,
        source=str(path),
    )
    validate(data, line_offset=1)
    return data


def validate(data: PoseData, robot: str = "irb120", *, line_offset: int | None = None) -> None:
    """Check shapes and physical sense; raise StationError naming the first problem.

    Joint angles must lie within `robot`'s limits plus station.inputs.poses'
    margin; poses are named 1-based (with the file line when `line_offset` is given)."""
    where = data.source or "poses"
    n = data.n_poses
    if n == 0:
        raise StationError(f"{where}: no poses")
    if data.joints_deg.shape != (n, 6):
        raise StationError(f"{where}: joints must be N x 6, got {data.joints_deg.shape}")
    if data.cartesian_mm is not None and data.cartesian_mm.shape != (n, 3):
        raise StationError(
            f"{where}: cartesian positions must be N x 3, got {data.cartesian_mm.shape}"
        )
    arrays = [data.joints_deg, data.length_mm] + (
        [data.cartesian_mm] if data.cartesian_mm is not None else []
    )
    if not all(np.all(np.isfinite(a)) for a in arrays):
        raise StationError(f"{where}: NaN or infinite values")
    bad = np.flatnonzero(data.length_mm <= 0)
    if bad.size:
        line = f" (line {int(bad[0]) + 1 + line_offset})" if line_offset is not None else ""
        raise StationError(
            f"{where}: cable length must be positive; "
            f"pose {int(bad[0]) + 1}{line} has L = {data.length_mm[bad[0]]:g} mm"
        )
    check_joint_limits(data.joints_deg, where, robot, line_offset=line_offset)


def write_csv(data: PoseData, path: str | Path) -> None:
    """Write poses in the RobotCali layout (x,y,z only when present)."""
    path = Path(path)
    with path.open("w", newline="", encoding="utf-8") as handle:
        writer = csv.writer(handle)
        if data.cartesian_mm is not None:
            writer.writerow(CSV_COLUMNS)
            for cart, q, length in zip(
                data.cartesian_mm, data.joints_deg, data.length_mm, strict=True
            ):
                writer.writerow([*map(_fmt, cart), *map(_fmt, q), _fmt(length)])
        else:
            writer.writerow((*JOINT_COLUMNS, "L"))
            for q, length in zip(data.joints_deg, data.length_mm, strict=True):
                writer.writerow([*map(_fmt, q), _fmt(length)])


EXPORT_DIGITS = 12  # significant digits: 1e-12 relative, far below any readout's resolution


def _fmt(value: float) -> str:
    """The value to EXPORT_DIGITS significant digits, without float noise or a trailing .0:
    -110.47000000000001 (a mean or a rounded readout in binary) is written -110.47, and
    any number of up to 12 significant digits reads back bit for bit."""
    return f"{float(value):.{EXPORT_DIGITS}g}"
