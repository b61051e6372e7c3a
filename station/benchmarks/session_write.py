"""Session store: per-pose append time (median, p95) and file size per pose.

Each append is one accepted pose with 50 raw samples (time, length, 6 joints), committed
as the collection does it (data, flush, counter, flush). Cases: the default (flush to the
operating system, which survives a killed process) and fsync=True (also survives a power
cut; depends on the disk). Also the time to read and validate the whole file back.

BENCH_SESSION_POSES sets the poses per case (default 300).
"""

from __future__ import annotations

import statistics
import tempfile
import time
from pathlib import Path

import numpy as np

from station.benchmarks.inputs import env_number
from station.benchmarks.measure import percentile
from station.session import PoseRecord, SessionWriter, read_session

RAW_SAMPLES = 50


def _record(i: int, rng: np.random.Generator) -> PoseRecord:
    t = 1.7e9 + i + np.sort(rng.uniform(0, 1, RAW_SAMPLES))
    length = 500 + rng.normal(0, 0.02, RAW_SAMPLES)
    joints = rng.uniform(-120, 120, (RAW_SAMPLES, 6))
    return PoseRecord(
        plan_index=i,
        t_start_s=float(t[0]),
        t_end_s=float(t[-1]),
        joints_deg=joints.mean(axis=0),
        joints_spread_deg=joints.std(axis=0),
        cartesian_mm=rng.uniform(-500, 500, 3),
        cartesian_spread_mm=np.full(3, 0.01),
        length_mm=float(length.mean()),
        length_spread_mm=float(length.std()),
        n_samples=RAW_SAMPLES,
        flags=0,
        raw_time_s=t,
        raw_length_mm=length,
        raw_joints_deg=joints,
    )


def _case(label: str, n_poses: int, fsync: bool) -> None:
    rng = np.random.default_rng(0)
    records = [_record(i, rng) for i in range(n_poses)]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.h5"
        times_ms: list[float] = []
        writer = SessionWriter.create(path, {}, {}, np.zeros((n_poses, 6)), fsync=fsync)
        for record in records:
            t0 = time.perf_counter()
            writer.append_pose(record)
            times_ms.append((time.perf_counter() - t0) * 1e3)
        writer.close(complete=True)
        empty = SessionWriter.create(Path(tmp) / "empty.h5", {}, {}, np.zeros((n_poses, 6)))
        empty.close(complete=True)
        size = path.stat().st_size
        size_empty = (Path(tmp) / "empty.h5").stat().st_size
        t0 = time.perf_counter()
        read_session(path)
        read_s = time.perf_counter() - t0
    times_ms.sort()
    p95 = percentile(times_ms, 0.95)
    print(
        f"{label:<18} append median {statistics.median(times_ms):6.2f} ms  p95 {p95:6.2f} ms"
        f"  max {times_ms[-1]:6.2f} ms  |  {(size - size_empty) / n_poses / 1024:5.2f} KiB/pose"
        f" ({size / 1024:.0f} KiB for {n_poses} poses)  |  read+validate {read_s * 1e3:.0f} ms"
    )


def main() -> None:
    n_poses = env_number("BENCH_SESSION_POSES", "300", int)
    print(f"{n_poses} poses, {RAW_SAMPLES} raw samples each (target: well under 10 ms/pose)")
    _case("flush (default)", n_poses, fsync=False)
    _case("flush + fsync", n_poses, fsync=True)
