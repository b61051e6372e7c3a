"""A flight through the drivers (the virtual cell in its own process) against the in-process
flight: `station.benchmarks.flying_drivers` for seeds BENCH_FLYING_SEEDS (default 0,1,2,3),
BENCH_FLYING_SECONDS (default 30) of path each.
"""

from __future__ import annotations

import json
import os

from station.benchmarks.flying_drivers import format_markdown, run_drivers_bench


def main() -> None:
    seeds = tuple(int(s) for s in os.environ.get("BENCH_FLYING_SEEDS", "0,1,2,3").split(","))
    seconds = float(os.environ.get("BENCH_FLYING_SECONDS", "30"))
    rows = run_drivers_bench(seeds, seconds, log=lambda text: print(f"  {text}", flush=True))
    print(format_markdown(rows), flush=True)
    print(json.dumps(rows), flush=True)


if __name__ == "__main__":
    main()
