"""Compensation benchmarks: closed-form and calibrated inverse kinematics (`station bench ik`),
and the IK acceptance of every robot file (`station bench ik --robot all`).

BENCH_IK_N sets the number of calibrated-IK targets (default 1000); BENCH_IK_POSES the
poses per robot of the acceptance (default 10,000).
"""

from __future__ import annotations

import os

from station.benchmarks.ik import format_family, format_ik, run_family, run_ik_bench


def main() -> None:
    n = int(os.environ.get("BENCH_IK_N", "1000"))
    print(format_ik(run_ik_bench(n, seed=0, repeats=5)), flush=True)
    poses = int(os.environ.get("BENCH_IK_POSES", "10000"))
    print(format_family(run_family(None, poses, seed=0)), flush=True)


if __name__ == "__main__":
    main()
