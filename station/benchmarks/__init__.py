"""Benchmarks of the station: figures, never pass/fail (the tests check behaviour).

`station bench NAME` (station/commands/bench.py: its options and wording) and `make bench`
(`suite`: every entry, sized by BENCH_* variables) run the same modules:

  paper, speed, ik, extrapolation,   `station bench NAME` and `make bench`: the paper's
  realistic, flying                  Table II re-run, identification and IK speed, and
                                     the virtual cells' accuracy
  robust (robust_report), unmodelled, downtime, validation_runs, collect_time, egm_rate,
  indicator_rate, session_write, tui_robot_time, flying_drivers    `make bench` only
  inputs, reports, measure,          shared: the default data and the comma lists,
  synthetic                          where the figures go, timings, synthetic poses
"""

from drivers.lazy_face import lazy_face

__getattr__, __dir__ = lazy_face(__name__)  # its modules, loaded on first use
