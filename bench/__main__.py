"""`make bench`: run every benchmark of `station.benchmarks.suite`, or those named."""

from __future__ import annotations

import sys

from station.benchmarks.suite import SUITE


def main(argv: list[str]) -> int:
    wanted = [name.removeprefix("bench_") for name in argv] or sorted(SUITE)
    for name in wanted:
        if name not in SUITE:
            print(f"bench: no benchmark {name!r}; have {', '.join(sorted(SUITE))}",
                  file=sys.stderr)
            return 2
        print(f"\n## bench_{name}\n", flush=True)
        SUITE[name]()
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
