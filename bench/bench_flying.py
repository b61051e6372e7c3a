"""Flying against stop-and-go collections: robot time against the aligned 3D error.

`station.benchmarks.flying` for seeds BENCH_FLYING_SEEDS (default 0,1,2,3) on sim.toml
and sim-real.toml: stop-and-go 30/60/120 poses, flying 15/30/45/60/120 s (the 60 s flight
validated on 30 poses), and on sim.toml the 60 s flight with the clock offset held and,
for the first seed, at joint speed fractions 0.12/0.18. Long: about 1 min per run on 2
cores (some 70 runs for four seeds).
"""

from __future__ import annotations

import os

from station.benchmarks.flying import format_markdown, run_flying_bench


def main() -> None:
    seeds = tuple(int(s) for s in os.environ.get("BENCH_FLYING_SEEDS", "0,1,2,3").split(","))
    doc = run_flying_bench(seeds, log=lambda text: print(f"  {text}", flush=True))
    print(format_markdown(doc), flush=True)


if __name__ == "__main__":
    main()
