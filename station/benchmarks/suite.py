"""What `make bench` (`python -m bench [NAME ...]`) runs: one entry per benchmark, each
printing its figures (never pass/fail). The figures come from the benchmark modules of
this package, as `station bench` prints them; the environment variables BENCH_* set the
sizes (each entry says which).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Callable

from station.benchmarks import (
    collect_time,
    egm_rate,
    ik,
    indicator_rate,
    paper,
    robust_report,
    session_write,
    speed,
    validation_runs,
)
from station.benchmarks import downtime as downtime_bench
from station.benchmarks import extrapolation as extrapolation_bench
from station.benchmarks import flying as flying_bench
from station.benchmarks import flying_drivers as flying_drivers_bench
from station.benchmarks import realistic as realistic_bench
from station.benchmarks import tui_robot_time as tui_robot_time_bench
from station.benchmarks import unmodelled as unmodelled_bench
from station.benchmarks.inputs import DEFAULT_DATA, env_list, env_number
from station.benchmarks.reports import log, log_indented
from station.session import load_poses


def identify() -> None:
    """The paper's Table II re-run (both models) and the speed runs, as `station bench
    paper` and `station bench speed` print them. BENCH_IDENTIFY_CV: the table's CV folds
    (default 10); BENCH_IDENTIFY_SIZES: the synthetic pose counts (default 1000,10000)."""
    cv = env_number("BENCH_IDENTIFY_CV", "10", int)
    sizes = env_list("BENCH_IDENTIFY_SIZES", "1000,10000", int)
    table = paper.run_paper(load_poses(DEFAULT_DATA), ("joints", "cartesian"), cv, 0, log=log)
    print(paper.format_markdown(table), flush=True)
    print("# Identification speed\n", flush=True)
    print(speed.format_speed(speed.run_speed(DEFAULT_DATA, sizes, seed=0, log=log)), flush=True)


def compensate() -> None:
    """Closed-form and calibrated inverse kinematics (`station bench ik`), and the IK
    acceptance of every robot file (`station bench ik --robot all`). BENCH_IK_N: the
    calibrated-IK targets (default 1000); BENCH_IK_POSES: the poses per robot (10,000)."""

    print(ik.format_ik(ik.run_ik_bench(env_number("BENCH_IK_N", "1000", int), seed=0,
                                       repeats=5)), flush=True)
    poses = env_number("BENCH_IK_POSES", "10000", int)
    print(ik.format_family(ik.run_family(None, poses, seed=0)), flush=True)


def flying_drivers() -> None:
    """A flight through the drivers (the virtual cell in its own process) against the
    in-process flight. BENCH_FLYING_SEEDS (0,1,2,3), BENCH_FLYING_SECONDS (30)."""
    seeds = env_list("BENCH_FLYING_SEEDS", "0,1,2,3", int)
    seconds = env_number("BENCH_FLYING_SECONDS", "30", float)
    rows = flying_drivers_bench.run_drivers_bench(seeds, seconds, log=log_indented)
    print(flying_drivers_bench.format_markdown(rows), flush=True)
    print(json.dumps(rows), flush=True)


def tui_robot_time() -> None:
    """The TUI's robot time against the CLI's for the same 120-pose plan on the virtual
    cell. BENCH_TUI_TIME_SCALE (0.25), BENCH_TUI_SEED (0)."""
    result = tui_robot_time_bench.compare(
        seed=env_number("BENCH_TUI_SEED", "0", int),
        time_scale=env_number("BENCH_TUI_TIME_SCALE", "0.25", float))
    print(f"TUI {result['tui_robot_time_s']:.1f} s, CLI {result['cli_robot_time_s']:.1f} s of "
          f"robot time for {result['poses']} poses (TUI / CLI {result['ratio']:.3f})",
          flush=True)


def unmodelled() -> None:
    """The virtual cell with an error the model lacks (fixtures/cells/sim-unmodelled.toml):
    the compensated true 3D error inside and outside the envelope. BENCH_SEEDS (0,1,2,3)."""
    seeds = tuple(env_list("BENCH_SEEDS", "0,1,2,3", int))
    doc = unmodelled_bench.run_unmodelled(seeds, log=log_indented)
    print(unmodelled_bench.format_markdown(doc), flush=True)


def downtime() -> None:
    """Robot downtime and answer times (issue 16): the plan's motion time, estimated robot
    time and predicted aligned 3D error per n, and cold wall times of identify, certify,
    verify and the TUI's identification step beside `python -c "import numpy"`.
    BENCH_DOWNTIME_RUNS: timed runs per command (default 5; 0 skips the wall times)."""

    runs = env_number("BENCH_DOWNTIME_RUNS", "5", int)
    wall = downtime_bench.wall_figures(runs) if runs > 0 else None
    print(downtime_bench.format_downtime(downtime_bench.motion_figures(),
                                         downtime_bench.prediction_figures(), wall), flush=True)


def extrapolation() -> None:
    """What `station bench extrapolation` prints. BENCH_EXTRAPOLATION_SEEDS: the virtual
    cell seeds (default 0,1,2,3)."""

    seeds = env_list("BENCH_EXTRAPOLATION_SEEDS", "0,1,2,3", int)
    doc = extrapolation_bench.run_extrapolation(seeds, log=log)
    print(extrapolation_bench.format_markdown(doc), flush=True)


def flying() -> None:
    """Flying against stop-and-go collections (`station.benchmarks.flying`) for seeds
    BENCH_FLYING_SEEDS (default 0,1,2,3) on sim.toml and sim-real.toml. Long: about 1 min
    per run on 2 cores (some 70 runs for four seeds)."""

    seeds = env_list("BENCH_FLYING_SEEDS", "0,1,2,3", int)
    doc = flying_bench.run_flying_bench(seeds, log=log_indented)
    print(flying_bench.format_markdown(doc), flush=True)


def realistic() -> None:
    """The realistic virtual cell (`station.benchmarks.realistic`): sim.toml and
    sim-real.toml, `--terms auto` against `none`, for seeds BENCH_REALISTIC_SEEDS (default
    0,1,2,3) at time scale BENCH_REALISTIC_TIME_SCALE (default 0.01), each run validated
    on 30 fresh poses. About 1.5 min per seed and cell on 2 cores."""

    seeds = env_list("BENCH_REALISTIC_SEEDS", "0,1,2,3", int)
    scale = env_number("BENCH_REALISTIC_TIME_SCALE", "0.01", float)
    doc = realistic_bench.run_realistic(seeds, time_scale=scale, log=log_indented)
    print(realistic_bench.format_markdown(doc), flush=True)


SUITE: dict[str, Callable[[], None]] = {
    "collect": collect_time.main,
    "compensate": compensate,
    "downtime": downtime,
    "egm": egm_rate.main,
    "extrapolation": extrapolation,
    "flying": flying,
    "flying_drivers": flying_drivers,
    "identify": identify,
    "indicator": indicator_rate.main,
    "realistic": realistic,
    "robust": robust_report.main,
    "session": session_write.main,
    "tui_robot_time": tui_robot_time,
    "unmodelled": unmodelled,
    "validate": validation_runs.main,
}


def main(names: list[str]) -> int:
    """Run the benchmarks `names` (`bench_` prefix allowed; none: every one) in turn, each
    under its heading; 2 for a name the suite lacks."""
    wanted = [name.removeprefix("bench_") for name in names] or sorted(SUITE)
    for name in wanted:
        if name not in SUITE:
            print(f"bench: no benchmark {name!r}; have {', '.join(sorted(SUITE))}",
                  file=sys.stderr)
            return 2
        print(f"\n## bench_{name}\n", flush=True)
        SUITE[name]()
    return 0
