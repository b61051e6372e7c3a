"""`station bench paper|speed|ik|extrapolation|realistic|flying`: the paper's Table II re-run,
identification and IK speed, calibrations checked beyond the poses they saw, and the
realistic virtual cell (`station bench realistic [--seeds 0,1,2,3] [--configs LIST]
[--time-scale 0.01] [--validate 30] [--out-dir DIR]`), and flying against stop-and-go
collections (`station bench flying [--seeds 0,1,2,3] [--configs LIST] [--poses 30,60,120]
[--flights 15,30,45,60,120] [--speed-fractions 0.12,0.18] [--out-dir DIR]`).

`station bench paper [--data CSV] [--cv 10] [--seed 0] [--models joints,cartesian]
[--out-dir DIR]` prints one table per model and writes DIR/bench-paper.md and
DIR/bench-paper.json. `station bench speed [--data CSV] [--sizes 1000,10000]
[--repeats 5] [--seed 0] [--out-dir DIR]` prints the timings (and writes
DIR/bench-speed.md and .json when --out-dir is given). `station bench ik [--n 1000]
[--seed 0] [--repeats 5]` times the inverse kinematics; `station bench ik --robot KEY|all
[--poses 10000]` checks it on every configuration of each robot file. `station bench extrapolation
[--seeds 0,1,2,3] [--config CELL.toml] [--out-dir DIR]` calibrates virtual cells on narrow
poses and checks them on wide ones (DIR/bench-extrapolation.md/.json). This module holds
the options and the wording; the benchmarks live in station.benchmarks.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable
from pathlib import Path
from typing import Any

from station import benchmarks, config, session
from station.benchmarks.inputs import data_path, parse_list
from station.benchmarks.reports import log, output_dir, write_report
from station.errors import StationError
from station.model.choices import MODELS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="benchmarks: the paper's Table II re-run, identification speed",
        description="Benchmarks of the identification engine (figures, not pass/fail).",
    )
    which = parser.add_subparsers(dest="bench", metavar="BENCH", required=True)
    for add in (_register_paper, _register_speed, _register_ik, _register_extrapolation,
                _register_realistic, _register_flying):
        add(which)


def _benchmark(which: argparse._SubParsersAction, name: str, run: Callable[..., int],
               help_text: str, description: str) -> argparse.ArgumentParser:
    """The parser of `station bench NAME`, which calls `run` with the parsed arguments."""
    parser = which.add_parser(name, help=help_text, description=description)
    parser.set_defaults(run=run)
    return parser


def _register_paper(which: argparse._SubParsersAction) -> None:
    paper = _benchmark(
        which, "paper", run_paper, "every method on the same poses beside the paper's Table II",
        "Re-run the paper's Table II (Before, M1..M9) on the same data for each model; print "
        "it and write bench-paper.md and bench-paper.json.",
    )
    _data_argument(paper)
    paper.add_argument("--cv", type=int, default=10, metavar="K", help="CV folds, 0 to skip")
    paper.add_argument("--seed", type=int, default=0, help="seed for CV folds and methods")
    paper.add_argument(
        "--models",
        default="joints,cartesian",
        metavar="LIST",
        help="comma-separated cable models, one table each (default joints,cartesian)",
    )
    _out_dir_argument(paper, "where to write bench-paper.md/.json")


def _register_speed(which: argparse._SubParsersAction) -> None:
    speed = _benchmark(
        which, "speed", run_speed,
        "identification time beside least_squares with finite differences",
        "Time ukf-slm on the fixture poses and lm on synthetic poses, each beside scipy "
        'least_squares(jac="2-point") on the same problem.',
    )
    _data_argument(speed)
    speed.add_argument(
        "--sizes", default="1000,10000", metavar="LIST", help="synthetic pose counts for lm"
    )
    _repeats_argument(speed)
    speed.add_argument("--seed", type=int, default=0, help="seed of the synthetic poses")
    _out_dir_argument(speed, "also write bench-speed.md/.json here", default=None)


def _register_ik(which: argparse._SubParsersAction) -> None:
    ik = _benchmark(
        which, "ik", run_ik, "closed-form nominal IK and calibrated IK: speed and accuracy",
        "Time the IRB 120's closed-form IK (10 x N poses, all configurations) and the "
        "calibrated IK (N random targets, a virtual cell's truth as the calibration), with "
        "the pose errors they leave.",
    )
    ik.add_argument("--n", type=int, default=1000, help="calibrated IK targets (default 1000)")
    ik.add_argument("--seed", type=int, default=0, help="virtual cell and target seed")
    _repeats_argument(ik)
    ik.add_argument("--robot", default=None, metavar="KEY[,KEY]|all",
                    help="check the IK of these robot files instead (all: every one): "
                         "--poses random poses, every configuration, FK(IK(x)) - x, nominal and "
                         "through the calibrated IK with a calibration drawn from the prior")
    ik.add_argument("--poses", type=int, default=10_000, help="poses per robot (--robot)")


def _register_extrapolation(which: argparse._SubParsersAction) -> None:
    extrapolation = _benchmark(
        which, "extrapolation", run_extrapolation,
        "calibrate a virtual cell on narrow poses, check on wide ones",
        "Virtual cells measured on RobotCali-like narrow poses, identified with --prior none "
        "and --prior tolerance (both models), checked on wide poses against the true lengths "
        "and the true 3D hook positions; print the table and write "
        "bench-extrapolation.md/.json (and, of the first seed, the wide poses and the "
        "calibrations, for `station evaluate`).",
    )
    _seeds_argument(extrapolation)
    extrapolation.add_argument("--config", type=Path, default=None, metavar="CELL.toml",
                               help="cell configuration (default: fixtures/cells/sim.toml)")
    _out_dir_argument(extrapolation, "where to write the files (default: here)")


def _register_realistic(which: argparse._SubParsersAction) -> None:
    realistic = _benchmark(
        which, "realistic", run_realistic,
        "the clean and the realistic virtual cell: geometric fits against term families",
        "`station run --sim --validate N` on fixtures/cells/sim.toml and sim-real.toml (the "
        "errors a real robot adds), identified with --terms auto and again with --terms "
        "none; truth checks, adequacy, prior scale, validation per seed. Prints the table "
        "and writes bench-realistic.md/.json.",
    )
    _seeds_argument(realistic)
    _configs_argument(realistic)
    realistic.add_argument("--time-scale", type=float, default=0.01, metavar="X",
                           help="virtual cell time scale (default 0.01)")
    realistic.add_argument("--validate", type=int, default=30, metavar="N",
                           help="validation poses per run (default 30)")
    _out_dir_argument(realistic, "where to write bench-realistic.md/.json (default: here)")


def _register_flying(which: argparse._SubParsersAction) -> None:
    fly = _benchmark(
        which, "flying", run_flying,
        "flying against stop-and-go collections: robot time against aligned 3D error",
        "`station run --sim` with 30, 60 and 120 poses and `station run --sim --flying S` "
        "for 15, 30, 45, 60 and 120 s on sim.toml and sim-real.toml (the 60 s flight with a "
        "30-pose validation run); on the first configuration also the 60 s flight with the "
        "clock offset held and, for the first seed, at slower joint speed fractions (the "
        "error against cable speed). Prints the table, the robot time to the 120-pose "
        "accuracy, and writes bench-flying.md/.json.",
    )
    _seeds_argument(fly)
    _configs_argument(fly)
    fly.add_argument("--poses", default="30,60,120", metavar="LIST",
                     help="stop-and-go plan sizes (default 30,60,120)")
    fly.add_argument("--flights", default="15,30,45,60,120", metavar="LIST",
                     help="flying path durations, s (default 15,30,45,60,120)")
    fly.add_argument("--speed-fractions", default="0.12,0.18", metavar="LIST",
                     help="joint speed fractions of the first seed's 60 s flight (default "
                          "0.12,0.18; '' for none)")
    fly.add_argument("--truth-poses", type=int, default=300, metavar="N",
                     help="fresh poses of the truth check (default 300)")
    _out_dir_argument(fly, "where to write bench-flying.md/.json (default: here)")


def _seeds_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--seeds", default="0,1,2,3", metavar="LIST",
                        help="virtual cell seeds (default 0,1,2,3)")


def _configs_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--configs", default=None, metavar="LIST",
                        help="cell configurations (default: sim.toml,sim-real.toml)")


def _repeats_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per case (median)")


def _data_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--data",
        type=Path,
        default=None,
        metavar="CSV",
        help="poses (CSV or HDF5 session; default the RobotCali 120-pose fixture)",
    )


def _out_dir_argument(parser: argparse.ArgumentParser, help_text: str,
                      default: Path | None = Path(".")) -> None:
    parser.add_argument("--out-dir", type=Path, default=default, help=help_text)


def _show(out_dir: Path | None, stem: str, markdown: str, doc: dict[str, Any]) -> None:
    """Print a benchmark's Markdown and, with `out_dir`, write it and its JSON there."""
    print(markdown, end="")
    if out_dir is not None:
        for path in write_report(out_dir, stem, markdown, doc):
            print(f"wrote {path}")


def _seeds(text: str) -> tuple[int, ...]:
    """--seeds: one integer or more."""
    return parse_list(text, "--seeds", int, "integers", required=True)


def _configs(text: str | None, default: tuple[str, ...]) -> tuple[str, ...]:
    """--configs: cell configuration files that exist (None: `default`)."""
    configs = default if text is None else parse_list(text, "--configs", str)
    for path in configs:
        if not Path(path).is_file():
            raise StationError(f"--configs: {path}: no such cell configuration file")
    return configs


def run_paper(args: argparse.Namespace) -> int:
    models = parse_list(args.models, "--models", str)
    unknown = [m for m in models if m not in MODELS]
    if not models or unknown:
        raise StationError(f"--models {args.models!r}: choose from {', '.join(MODELS)}")
    out_dir = output_dir(args.out_dir)
    data = session.load_poses(data_path(args.data))
    doc = benchmarks.paper.run_paper(data, models, args.cv, args.seed, log=log)  # type: ignore[arg-type]
    _show(out_dir, "bench-paper", benchmarks.paper.format_markdown(doc), doc)
    return 0


def run_speed(args: argparse.Namespace) -> int:
    sizes = parse_list(args.sizes, "--sizes", int, "pose counts of 50 or more", required=True,
                       at_least=50)
    if args.repeats < 1:
        raise StationError(f"--repeats must be at least 1, got {args.repeats}")
    out_dir = None if args.out_dir is None else output_dir(args.out_dir)
    doc = benchmarks.speed.run_speed(data_path(args.data), sizes, args.seed, args.repeats,
                                     log=log)
    _show(out_dir, "bench-speed", benchmarks.speed.format_speed(doc) + "\n", doc)
    return 0


def run_ik(args: argparse.Namespace) -> int:
    if args.n < 10 or args.repeats < 1 or args.poses < 10:
        raise StationError("--n and --poses must be at least 10 and --repeats at least 1")
    ik = benchmarks.ik
    if args.robot is not None:
        keys = None if args.robot == "all" else parse_list(args.robot, "--robot", str)
        print(ik.format_family(ik.run_family(keys, args.poses, args.seed)))
        return 0
    print(ik.format_ik(ik.run_ik_bench(args.n, args.seed, args.repeats)))
    return 0


def run_extrapolation(args: argparse.Namespace) -> int:
    seeds = _seeds(args.seeds)
    out_dir = output_dir(args.out_dir)
    extrapolation = benchmarks.extrapolation
    keep: dict = {}
    doc = extrapolation.run_extrapolation(seeds, config.cell.load_config(args.config), log=log,
                                          keep=keep)
    _show(out_dir, "bench-extrapolation", extrapolation.format_markdown(doc), doc)
    wide, calibrations = extrapolation.write_kept(keep, out_dir)
    print(f"wrote {wide} (seed {seeds[0]}, true lengths)")
    for path in calibrations:
        print(f"wrote {path} (seed {seeds[0]}; try: station evaluate {path} {wide} --out E.json)")
    return 0


def run_realistic(args: argparse.Namespace) -> int:
    seeds = _seeds(args.seeds)
    if not args.time_scale > 0 or args.validate < 3:
        raise StationError("--time-scale must be > 0 and --validate at least 3")
    realistic = benchmarks.realistic
    configs = _configs(args.configs, realistic.CONFIGS)
    out_dir = output_dir(args.out_dir)
    doc = realistic.run_realistic(seeds, configs, time_scale=args.time_scale,
                                  validate=args.validate, log=log)
    _show(out_dir, "bench-realistic", realistic.format_markdown(doc), doc)
    return 0


def run_flying(args: argparse.Namespace) -> int:
    seeds = _seeds(args.seeds)
    poses = parse_list(args.poses, "--poses", int, positive=True)
    flights = parse_list(args.flights, "--flights", float, positive=True)
    fractions = parse_list(args.speed_fractions, "--speed-fractions", float, positive=True)
    if any(f > 1 for f in fractions):
        raise StationError(f"--speed-fractions {args.speed_fractions!r}: each in (0, 1]")
    if args.truth_poses < 10:
        raise StationError("--truth-poses must be at least 10")
    flying = benchmarks.flying
    configs = _configs(args.configs, flying.CONFIGS)
    out_dir = output_dir(args.out_dir)
    doc = flying.run_flying_bench(seeds, configs, poses=poses, flights_s=flights,
                                  speed_fractions=fractions, truth_poses=args.truth_poses,
                                  log=log)
    _show(out_dir, "bench-flying", flying.format_markdown(doc), doc)
    return 0
