"""Writer process for the session kill test: writes deterministic poses, reports each one.

Run as `python session_kill_writer.py PATH N_PLAN`: creates the session, or resumes it if
PATH exists (if it is already complete, just prints "done"); prints "ready"; then for every
plan pose not yet stored appends `make_record(i)` and prints "written i" (flushed) once
`append_pose` has returned; closes the session complete and prints "done". The test kills
it with SIGKILL at random moments and checks the file against `make_record`.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

from station.session import PoseFlag, PoseRecord, SessionWriter, read_session

RAW_SAMPLES = 50
IDENTITY = {
    "robot": {
        "model": "IRB 120",
        "serial": "120-504321",
        "controller": "IRC5 Compact",
        "robotware": "6.15.03",
    },
    "sensor": {"model": "drawstring 1000 mm", "serial": "DS-77"},
    "indicator": {"model": "Modbus indicator", "serial": "IND-9", "register_map": {"length": 0}},
    "operator": "kill-test",
}
CONFIG = {"samples_per_pose": RAW_SAMPLES, "test": "kill"}


def make_plan(n_plan: int) -> np.ndarray:
    return np.random.default_rng(12345).uniform(-120.0, 120.0, (n_plan, 6))


def make_record(plan_index: int) -> PoseRecord:
    """The pose the script writes for `plan_index` (same values every run)."""
    rng = np.random.default_rng(1000 + plan_index)
    t0 = 1.7e9 + 10.0 * plan_index
    raw_time = t0 + np.sort(rng.uniform(0.0, 1.0, RAW_SAMPLES))
    raw_length = 500.0 + rng.normal(0.0, 0.02, RAW_SAMPLES)
    raw_joints = rng.uniform(-120.0, 120.0, (RAW_SAMPLES, 6))
    has_cartesian = plan_index % 5 != 0
    flags = PoseFlag.NONE if has_cartesian else PoseFlag.NO_CARTESIAN
    if plan_index % 7 == 0:
        flags |= PoseFlag.RETRIED
    return PoseRecord(
        plan_index=plan_index,
        t_start_s=float(raw_time[0]),
        t_end_s=float(raw_time[-1]),
        joints_deg=raw_joints.mean(axis=0),
        joints_spread_deg=raw_joints.std(axis=0),
        cartesian_mm=rng.uniform(-500.0, 500.0, 3) if has_cartesian else None,
        cartesian_spread_mm=rng.uniform(0.0, 0.01, 3) if has_cartesian else None,
        length_mm=float(raw_length.mean()),
        length_spread_mm=float(raw_length.std()),
        n_samples=RAW_SAMPLES,
        flags=int(flags),
        raw_time_s=raw_time,
        raw_length_mm=raw_length,
        raw_joints_deg=raw_joints if plan_index % 3 else None,
    )


def main(path: Path, n_plan: int) -> None:
    if path.exists() and read_session(path).complete:  # killed after the complete close
        print("done", flush=True)
        return
    if path.exists():
        writer = SessionWriter.resume(path)
    else:
        writer = SessionWriter.create(path, IDENTITY, CONFIG, make_plan(n_plan))
    print("ready", flush=True)
    for i in range(n_plan):
        if i not in writer.done_plan_indices:
            writer.append_pose(make_record(i))
            print(f"written {i}", flush=True)
    writer.close(complete=True)
    print("done", flush=True)


if __name__ == "__main__":
    main(Path(sys.argv[1]), int(sys.argv[2]))
