"""The realistic virtual cell: sim.toml and sim-real.toml, `--terms auto` against `none`.

`station.benchmarks.realistic` for seeds BENCH_REALISTIC_SEEDS (default 0,1,2,3) at time
scale BENCH_REALISTIC_TIME_SCALE (default 0.01), each run validated on 30 fresh poses:
the issue-22 acceptance figures (aligned 3D error of the geometric and the term fits,
adequacy, prior scale, compensated validation). About 1.5 min per seed and cell on 2
cores (12 min in all).
"""

from __future__ import annotations

import os

from station.benchmarks.realistic import format_markdown, run_realistic


def main() -> None:
    seeds = tuple(int(s) for s in os.environ.get("BENCH_REALISTIC_SEEDS", "0,1,2,3").split(","))
    scale = float(os.environ.get("BENCH_REALISTIC_TIME_SCALE", "0.01"))
    doc = run_realistic(seeds, time_scale=scale, log=lambda text: print(f"  {text}", flush=True))
    print(format_markdown(doc), flush=True)


if __name__ == "__main__":
    main()
