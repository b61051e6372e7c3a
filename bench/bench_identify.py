"""Identification benchmarks: the paper's Table II re-run (both models) and the speed runs.

Prints what `station bench paper` and `station bench speed` print, from the same
functions (station.benchmarks). BENCH_IDENTIFY_CV sets the CV folds of the table
(default 10); BENCH_IDENTIFY_SIZES the synthetic pose counts (default 1000,10000).
"""

from __future__ import annotations

import os
import sys

from station.benchmarks.paper import format_markdown, run_paper
from station.benchmarks.speed import format_speed, run_speed
from station.commands.bench import DEFAULT_DATA
from station.datafiles.poses import load_poses


def _log(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def main() -> None:
    cv = int(os.environ.get("BENCH_IDENTIFY_CV", "10"))
    sizes = tuple(int(s) for s in os.environ.get("BENCH_IDENTIFY_SIZES", "1000,10000").split(","))
    table = run_paper(load_poses(DEFAULT_DATA), ("joints", "cartesian"), cv, 0, log=_log)
    print(format_markdown(table), flush=True)
    print("# Identification speed\n", flush=True)
    print(format_speed(run_speed(DEFAULT_DATA, sizes, seed=0, log=_log)), flush=True)


if __name__ == "__main__":
    main()
