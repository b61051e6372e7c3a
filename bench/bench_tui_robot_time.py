"""The TUI's robot time against the CLI's for the same 120-pose plan on the virtual cell
(`station.benchmarks.tui_robot_time`); BENCH_TUI_TIME_SCALE (default 0.25), BENCH_TUI_SEED
(default 0).
"""

from __future__ import annotations

import json
import os

from station.benchmarks.tui_robot_time import compare


def main() -> None:
    result = compare(seed=int(os.environ.get("BENCH_TUI_SEED", "0")),
                     time_scale=float(os.environ.get("BENCH_TUI_TIME_SCALE", "0.25")))
    print(f"TUI {result['tui_robot_time_s']:.1f} s, CLI {result['cli_robot_time_s']:.1f} s of "
          f"robot time for {result['poses']} poses (TUI / CLI {result['ratio']:.3f})")
    print(json.dumps(result), flush=True)


if __name__ == "__main__":
    main()
