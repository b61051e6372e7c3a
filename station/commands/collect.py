"""`station collect` (one session, pose by pose) and `station run` (the whole calibration).

    station collect --plan PLAN.csv --out S.h5 [--config CELL.toml] [--unattended]
                    [--sim [--seed S] [--faults SPEC] [--time-scale X]] [--resume]
    station collect --flying SECONDS --out F.h5 [--config CELL.toml | --sim [--seed S]]
                    [--resume]
    station run --sim [--seed S] --out DIR [--operator NAME] [--validate N] [--n 120]
                [--faults SPEC] [--time-scale X]

`collect` prints one progress line per pose (pose k of N, elapsed, time left, last
spread) on stderr, rewritten in place on a terminal. Ctrl-C stops after the current pose
and leaves a session that `--resume` continues; a second Ctrl-C aborts at once (the
session keeps every pose committed before). A device that stops answering (a pulled
cable) is waited for, up to [collect] max_outage_s, with one line when it goes and one
when it is back; Ctrl-C during the wait stops after that pose. Attended (without --unattended) the
operator moves the robot and reviews each pose at the prompt (with --sim the prompt's
confirmation jogs the virtual robot, standing in for the teach pendant). Exit 0 complete,
1 stopped early (`q`, end of input), 130 stopped by Ctrl-C (143 by SIGTERM), 2 bad input.
A flight (--flying) stops on Ctrl-C after the move in progress; --resume restarts it at
that move, and `station identify` takes it as it stands.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
from collections.abc import Callable, Sequence
from pathlib import Path
from types import FrameType
from typing import TYPE_CHECKING, Protocol, TextIO

from station import collect, config, inputs, model
from station import run as steps
from station import sim as virtual_cell
from station.commands.history import add_registry_option, open_registry
from station.errors import StationError
from station.inputs.files import check_output_dir, check_output_file
from station.inputs.outputs import add_force_option, archive, archived_line, refuse_existing
from station.inputs.progress import StageProgress
from station.model.choices import DEFAULT_MODEL, MODELS
from station.model.digest import sha256_file

if TYPE_CHECKING:
    from station.collect.events import CollectEvent
    from station.collect.procedure import Collector
    from station.config.cell import CellConfig
    from station.registry import RegistryLocation
    from station.run.collection import SimRequest

SignalHandler = Callable[[int, FrameType | None], object] | int | None  # as signal.signal takes


class Stoppable(Protocol):
    """What Ctrl-C stops: a collector (after its pose) or a flight (after its move)."""

    def stop(self) -> None: ...


class Jogger(Protocol):
    """The virtual cell as the teach pendant: it moves the robot where the operator would."""

    def jog_to(self, target_deg: Sequence[float]) -> None: ...


def add_sim_options(p: argparse.ArgumentParser) -> None:
    """--seed, --faults, --time-scale: the virtual cell's options, for every command with
    --sim (collect, run, validate, check); `sim_request` reads them back."""
    p.add_argument("--seed", type=int, help="virtual cell seed (default: [sim] seed)")
    p.add_argument("--faults", metavar="SPEC",
                   help="inject faults, e.g. crc=0.1,drop=0.05,rws503=1,egm_loss=0.01")
    p.add_argument("--time-scale", type=float, metavar="X",
                   help="run the virtual cell X times real time (0.01 = 100x faster; "
                        "default: [sim] time_scale)")


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "collect",
        help="measure the poses of a plan into a session file (HDF5)",
        description="Move to each plan pose, wait until it settles, sample the cable length "
        "and the joints, check and store the pose. Ctrl-C stops after the current pose.",
    )
    p.add_argument("--plan", type=Path,
                   help="plan CSV (index,q1..q6), RobotCali CSV or session to re-measure "
                        "(not needed with --resume)")
    p.add_argument("--out", type=Path, required=True, help="session file to write (.h5)")
    p.add_argument("--config", type=Path, metavar="CELL.toml",
                   help="cell configuration (default: fixtures/cells/sim.toml)")
    p.add_argument("--sim", action="store_true",
                   help="start the virtual cell's fakes in a process of their own and collect "
                        "from them")
    add_sim_options(p)
    p.add_argument("--unattended", action="store_true",
                   help="move the robot through RWS (StationMove) instead of by the operator")
    p.add_argument("--flying", type=float, metavar="SECONDS",
                   help="a flying collection instead: the robot runs a continuous path of about "
                        "SECONDS through D-optimal poses (the station moves it) while the "
                        "indicator is read back to back and EGM streams the joints; both "
                        "streams raw into --out (station identify FILE identifies it; with "
                        "--sim the virtual cell runs in real time)")
    p.add_argument("--max-cable-speed", type=float, metavar="MM_S",
                   help="--flying: the sensor's rated cable speed (default 1000 mm/s)")
    p.add_argument("--resume", action="store_true",
                   help="continue a stopped or killed session (--out) where it ended; with "
                        "--flying: restart the flight at the move it stopped in")
    p.add_argument("--operator", default="", help="operator name for the session")
    add_force_option(p, "session (not with --resume)", record=True)
    p.set_defaults(run=run_collect)

    r = subparsers.add_parser(
        "run",
        help="the whole calibration on the virtual cell: plan, collect, identify, certify",
        description="Plan, collect unattended, identify with ukf-slm (joints and cartesian "
        "models), write the calibrations (and the certificate) into DIR, and check the "
        "calibration against the virtual cell's hidden truth on fresh poses. Exit as "
        "certify: 0 for a PASS certificate (it needs --operator and --validate N), 1 "
        "otherwise, 2 bad input. With --flying (no certificate): 0 once --validate N "
        "shows the compensation reduce the error, 1 otherwise.",
    )
    r.add_argument("--sim", action="store_true", required=True,
                   help="run on the virtual cell (the only cell `run` supports)")
    r.add_argument("--out", type=Path, required=True, metavar="DIR", help="output directory")
    r.add_argument("--config", type=Path, metavar="CELL.toml",
                   help="cell configuration (default: fixtures/cells/sim.toml)")
    r.add_argument("--n", type=int, help="poses in the plan (default 120; not with --flying)")
    add_registry_option(r)
    r.add_argument("--truth-poses", type=int, default=300,
                   help="fresh poses for the truth check (default 300)")
    r.add_argument("--method", default="ukf-slm", help="identification method (default ukf-slm)")
    r.add_argument("--cv", type=int, default=10, help="cross-validation folds (default 10)")
    r.add_argument("--reference-every", type=int, metavar="N",
                   help="visit the first pose again after every N poses (cable-zero drift)")
    r.add_argument("--operator", default="",
                   help="operator name for the session and the certificate (without it the "
                   "certificate is INCOMPLETE: exit 1)")
    r.add_argument("--validate", type=int, metavar="N",
                   help="after identification, a validation run on N fresh poses, 3 to 500 "
                        "(DIR/validation.json, DIR/validation.h5; station validate)")
    r.add_argument("--model", choices=MODELS, default=DEFAULT_MODEL,
                   help=f"the calibration --validate applies (default {DEFAULT_MODEL}, as "
                   "every command's)")
    r.add_argument("--terms", default="auto", metavar="auto|none|LIST",
                   help="non-geometric terms of the model (station identify --terms; default "
                        "auto)")
    r.add_argument("--flying", type=float, metavar="SECONDS",
                   help="a flying collection of about SECONDS of readings along a continuous "
                        "path, flown in real time through the drivers (cartesian calibration, "
                        "no certificate; --time-scale paces the validation only; default: "
                        "stop-and-go)")
    r.add_argument("--clock-offset", choices=("identify", "none"),
                   help="--flying: identify the clock offset (default) or take the clocks as "
                        "one (the benchmark's comparison)")
    r.add_argument("--max-cable-speed", type=float, metavar="MM_S",
                   help="--flying: the sensor's rated cable speed (default 1000 mm/s)")
    r.add_argument("--resume", action="store_true",
                   help="--flying: restart a killed flight in DIR/flying.h5 at the move it "
                        "stopped in (the stored readings are kept; a complete one is not "
                        "flown again), then identify; what the earlier run recorded is kept")
    r.add_argument("--force", action="store_true",
                   help="DIR holding an earlier run: move everything in it into "
                        "DIR/archived/<UTC time>/ first (without it: exit 2, a run folder is "
                        "a record)")
    add_sim_options(r)
    r.set_defaults(run=run_run)


# -- progress ------------------------------------------------------------------------------

def _clock(seconds: float | None) -> str:
    if seconds is None:
        return "--:--"
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    m, s = divmod(rest, 60)
    return f"{h}:{m:02d}:{s:02d}" if h else f"{m:d}:{s:02d}"


class ProgressPrinter:
    """Subscriber: the progress line and one line per rejection, skip, device error and
    device outage (gone, back)."""

    LINES = ("rejected", "skipped", "device_error", "stopped", "paused")  # one line each

    def __init__(self, stream: TextIO | None = None, offset: int = 0,
                 total: int | None = None) -> None:
        self.stream = stream or sys.stderr
        self.tty = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.offset = offset  # poses stored before this run (resume)
        self.total = total
        self._open_line = False

    def _line(self, text: str, transient: bool = False) -> None:
        if self.tty:
            self.stream.write("\r\033[K" + text + ("" if transient else "\n"))
            self._open_line = transient
        else:
            self.stream.write(text + "\n")
        self.stream.flush()

    def __call__(self, event: CollectEvent) -> None:
        events = collect.events
        p = event.payload
        if isinstance(p, events.Progress):
            total = self.total if self.total is not None else p.total
            spread = "n/a" if p.last_spread_mm is None else f"{p.last_spread_mm:.4f} mm"
            self._line(
                f"pose {self.offset + p.done} of {total}  elapsed {_clock(p.elapsed_s)}  "
                f"left {_clock(p.eta_s)}  last spread {spread}  "
                f"({p.accepted} stored, {p.skipped} skipped, {p.rejected} retried)",
                transient=True,
            )
        elif isinstance(p, events.DeviceLost):
            self._line(f"{p.device}: {p.error} — waiting for it to come back (Ctrl-C stops "
                       f"after this pose)")
        elif event.kind == events.EventKind.DEVICE_BACK:
            self._line(event.message)
        elif event.kind in self.LINES:  # "stopped after 16 of 40 poses", not "stopped: stopped"
            said = event.message.startswith(event.kind)
            self._line(event.message if said else f"{event.kind}: {event.message}")
        elif event.kind == events.EventKind.RUN_FINISHED and self._open_line:
            self.stream.write("\n")
            self.stream.flush()


class ConsoleOperator:
    """Subscriber for attended collection at the terminal: prompts and answers."""

    def __init__(self, collector: Collector, cell: Jogger | None = None) -> None:
        self.collector = collector
        self.cell = cell

    def _ask(self, prompt: str) -> str:
        sys.stderr.write(prompt)
        sys.stderr.flush()
        line = sys.stdin.readline()
        if not line:  # end of input: nobody is there to answer
            return "q"
        return line.strip().lower()

    def __call__(self, event: CollectEvent) -> None:
        c = self.collector
        p = event.payload
        if isinstance(p, collect.events.AwaitingMove):
            target = " ".join(f"{v:.2f}" for v in p.target_deg)
            answer = self._ask(f"\nmove the robot to [{target}] deg; Enter when there, "
                               f"s = skip, q = stop: ")
            if answer == "q":
                c.stop()
            elif answer == "s":
                c.skip("skipped by the operator")
            else:
                if self.cell is not None:
                    self.cell.jog_to(p.target_deg)
                c.confirm_moved()
        elif isinstance(p, collect.events.AwaitingReview):
            check = p.check
            problems = "; ".join(p.problems) or "ok"
            answer = self._ask(f"L = {check.length_mm:.4f} mm, spread {check.length_spread_mm:.4f}"
                               f" mm: {problems}. Enter = accept, r = retake, s = skip, "
                               f"q = stop: ")
            {"q": c.stop, "r": c.retake, "s": c.skip}.get(answer, c.accept)()


# -- collect -------------------------------------------------------------------------------

class _Interrupts:
    """First Ctrl-C (or SIGTERM): stop after the current pose. Second: abort. `exit_code`:
    128 + the first signal's number (130 for Ctrl-C, as every command exits when
    interrupted), None when there was none."""

    def __init__(self, collector: Stoppable, what: str = "pose") -> None:
        self.collector = collector
        self.what = what
        self.count = 0
        self.exit_code: int | None = None
        self._previous: dict[int, SignalHandler] = {}

    def _handler(self, signum: int, frame: FrameType | None) -> None:
        self.count += 1
        if self.count == 1:
            self.exit_code = 128 + int(signum)
            sys.stderr.write(f"\nstopping after the current {self.what} (Ctrl-C again to "
                             f"abort)\n")
            sys.stderr.flush()
            self.collector.stop()
        else:
            raise KeyboardInterrupt

    def __enter__(self) -> _Interrupts:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handler)
        return self

    def __exit__(self, *exc: object) -> None:
        for sig, previous in self._previous.items():
            signal.signal(sig, previous)


def parse_faults(spec: str) -> None:
    """Refuse a bad --faults SPEC (StationError) before anything is written or shown."""
    virtual_cell.CellFaults.parse(spec)


def sim_request(args: argparse.Namespace) -> SimRequest | None:
    """The SimRequest of `add_sim_options`' values with --sim, None without (refusing them)."""
    if not getattr(args, "sim", False):
        for name in ("seed", "faults", "time_scale"):
            if getattr(args, name, None) is not None:
                raise StationError(f"--{name.replace('_', '-')} needs --sim")
        return None
    if args.time_scale is not None and not (math.isfinite(args.time_scale)
                                            and args.time_scale > 0):
        raise StationError(f"--time-scale {args.time_scale}: must be a number > 0")
    if args.faults:
        parse_faults(args.faults)  # a bad spec is refused before anything is written
    return steps.SimRequest(seed=args.seed, faults=args.faults, time_scale=args.time_scale)


def run_collect(args: argparse.Namespace) -> int:
    load_config = config.cell.load_config
    sim = sim_request(args)
    if sim is None and args.config is None and not args.resume:
        raise StationError("collect needs --config CELL.toml for a real cell (or --sim)")
    if args.flying is not None:
        return _collect_flying(args, sim)
    if args.max_cable_speed is not None:
        raise StationError("--max-cable-speed needs --flying (a stop-and-go collection reads "
                           "the cable at rest)")
    if args.resume and not args.out.exists():
        raise StationError(f"{args.out}: no such session to resume")
    check_output_file(args.out, "session")
    if args.force and args.resume:
        raise StationError("--force archives an existing session, --resume continues it: "
                           "give one of them")
    if not args.resume:
        refuse_existing([args.out], "session", force=args.force, record=True)
    cell = load_config(args.config) if (args.config or not args.resume) else None
    plan = None
    if args.plan is not None:
        # a given plan is measured in its order: its cable must clear (checked when new)
        plan = steps.plan_from_file(cell or load_config(None), args.plan,
                                    check_clearance=not args.resume).joints_deg
    if args.force and (moved := archive([args.out])):
        print(archived_line(moved, f"session {args.out.name}"))
    request = steps.CollectRequest(cell=cell, plan_joints_deg=plan,
                                   plan_file=str(args.plan) if args.plan else "", sim=sim,
                                   attended=not args.unattended, resume=args.resume,
                                   operator=args.operator)
    with steps.open_collection(request, args.out) as (run, virtual_cell):
        run.subscribe(ProgressPrinter(offset=len(run.plan) - len(run.collector.todo),
                                      total=len(run.plan)))
        if run.attended:
            run.subscribe(ConsoleOperator(run.collector, virtual_cell))
        with _Interrupts(run.collector) as interrupts:
            summary = run.run()
    if summary.stopped and summary.stop_reason != "stop requested":
        raise StationError(f"collection stopped: {summary.stop_reason} (continue with --resume)")
    print(f"{args.out}: {len(summary.accepted)} poses stored in this run, "
          f"{len(summary.skipped)} skipped, {summary.rejected} attempts rejected, "
          f"{summary.elapsed_s:.1f} s")
    for index, reason in sorted(summary.skipped.items()):
        print(f"  skipped pose {index + 1} of the plan (plan index {index}): {reason}")
    if summary.stopped:
        print(f"stopped before the end of the plan; continue with: station collect --out "
              f"{args.out} --resume{' --sim' if sim is not None else ''}")
        # done, but the session is not complete: scripts must not go on to identify
        return interrupts.exit_code or 1
    return 0


class _FlightStop:
    """What `_Interrupts` stops in a flight: the moves after the one in progress."""

    def __init__(self) -> None:
        self.event = threading.Event()

    def stop(self) -> None:
        self.event.set()


def _collect_flying(args: argparse.Namespace, sim: SimRequest | None) -> int:
    bounds = inputs.bounds
    bounds.FLYING_S.check("--flying", args.flying)
    bounds.MAX_CABLE_SPEED_MM_S.check("--max-cable-speed", args.max_cable_speed)
    for given, flag in ((args.plan, "--plan"), (args.force, "--force"),
                        (sim and sim.faults, "--faults"),
                        (sim and sim.time_scale is not None, "--time-scale")):
        if given:
            raise StationError(f"--flying takes no {flag} (its path is planned for the cell; "
                               f"the virtual cell flies in real time)")
    check_output_file(args.out, "flying collection")
    if not args.resume:
        refuse_existing([args.out], "flying collection", force=False, record=True)
    stopper = _FlightStop()
    with _Interrupts(stopper, "move") as interrupts, \
            StageProgress("collect --flying", "planning the flying path") as beat:
        result = steps.collect_flying_cell(
            steps.FlyingCollectRequest(config.cell.load_config(args.config), args.flying,
                                       sim_seed=sim.seed if sim else None, sim=sim is not None,
                                       max_cable_speed_mm_s=args.max_cable_speed,
                                       resume=args.resume),
            args.out, stop=stopper.event, report=beat.until(print))
    if not result["complete"]:
        again = " ".join(["station collect --flying", f"{args.flying:g}", "--out",
                          str(args.out), *(["--config", str(args.config)] if args.config
                                           else []),
                          *(["--sim"] if sim else []),
                          *(["--seed", str(sim.seed)] if sim and sim.seed is not None else []),
                          "--resume"])
        print(f"the flight was stopped before the end of its path: continue it with: {again}; "
              f"or identify it as it stands: station identify {args.out} --out CAL.json")
        return interrupts.exit_code or 1
    print(f"identify it with: station identify {args.out} --out CAL.json")
    return 0


# -- run -----------------------------------------------------------------------------------

def flying_exit_code(summary: dict) -> int:
    """A flying run writes no certificate: 0 once a validation run showed its compensation
    reduce the distance error (as `station validate`), else 1."""
    validation = summary.get("validation")
    if validation is None:
        return 1
    return 0 if validation["compensated"] < validation["uncompensated"] else 1


def say_now(line: str) -> None:
    """A report line on stdout, flushed (a pipe sees it as it happens)."""
    print(line, flush=True)


def check_run_args(args: argparse.Namespace) -> None:
    """`station run`'s sizes within their bounds (station.inputs.bounds) and no option that
    means nothing with the others, before anything is written or started."""
    bounds = inputs.bounds
    bounds.POSES.check("--n", args.n)
    bounds.TRUTH_POSES.check("--truth-poses", args.truth_poses)
    if args.cv:  # 0: no cross-validation
        bounds.CV_FOLDS.check("--cv", args.cv)
    bounds.VALIDATION_POSES.check("--validate", args.validate)
    bounds.FLYING_S.check("--flying", args.flying)
    bounds.MAX_CABLE_SPEED_MM_S.check("--max-cable-speed", args.max_cable_speed)
    if args.flying is None:
        for flag, given in (("--max-cable-speed", args.max_cable_speed),
                            ("--clock-offset", args.clock_offset)):
            if given is not None:
                raise StationError(f"{flag} needs --flying (a stop-and-go run reads the cable "
                                   f"at rest, on one clock)")
        if args.resume:
            raise StationError("--resume needs --flying (a stopped stop-and-go run continues "
                               "with station collect --resume)")
        return
    for flag, given in (("--n", args.n), ("--reference-every", args.reference_every),
                        ("--faults", args.faults), ("--operator", args.operator or None),
                        ("--registry", args.registry)):
        if given is not None:
            raise StationError(f"--flying takes no {flag} (a flight's path is planned for its "
                               f"duration and it writes no certificate)")
    if args.method != "ukf-slm":
        raise StationError(f"--flying takes no --method {args.method}: a flight is "
                           f"identified with slm (its readings come with EGM's flange "
                           f"positions: the cartesian model)")


def run_run(args: argparse.Namespace) -> int:
    sim = sim_request(args)
    check_run_args(args)
    check_output_dir(args.out, "run's files")
    terms = model.terms.families.parse_terms(args.terms)
    cell = config.cell.load_config(args.config)
    registry = None
    if args.flying is None or args.force:
        registry = steps.checked_registry(args.registry, cell)  # before any device starts
    with inputs.run_folder.claim_run_folder(args.out, force=args.force,
                                            resume=args.resume) as claimed:
        if claimed.archived:
            _note_archived(claimed.archived, registry)
        if args.flying is not None:
            return _run_flying(args, cell, sim, terms)
        request = steps.PipelineRequest(
            cell=cell, sim=sim, n_poses=120 if args.n is None else args.n,
            truth_poses=args.truth_poses, method=args.method, cv_folds=args.cv,
            reference_every=args.reference_every, validate_poses=args.validate or 0,
            validate_model=args.model, registry=registry, operator=args.operator,
            terms=terms)
        result = steps.run_pipeline(request, args.out, report=say_now,
                                    subscribers=[ProgressPrinter()])
    if not result.complete:
        print(f"collection was stopped; continue with: station collect --out "
              f"{result.session_path} --resume --sim")
    elif result.certificate is None:
        print("exit 1: the certificate was not written (the line \"certificate: not "
              "written\" above says why)")
    elif result.exit_code:
        print(f"exit 1: the certificate is {result.certificate.verdict} "
              f"(the rules above say what to do)")
    return result.exit_code


def _note_archived(moves: list[tuple[Path, Path]], registry: RegistryLocation | None) -> None:
    """Say where --force moved the earlier run, and tell the history where its recorded
    files went (a certificate of it stays verifiable)."""
    print(archived_line(moves, "run"))
    files = [(old, new, sha256_file(new)) for old, new in moves if new.is_file()]
    if registry is not None and files:
        with open_registry(registry) as reg:
            reg.record_moves(files)


def _run_flying(args: argparse.Namespace, cell: CellConfig, sim: SimRequest,
                terms: str | tuple[str, ...]) -> int:
    summary = steps.run_flying(steps.FlyingRequest(
        cell, args.flying, seed=sim.seed, cv_folds=args.cv, truth_poses=args.truth_poses,
        terms=terms, identify_offset=args.clock_offset != "none", time_scale=sim.time_scale,
        resume=args.resume, validate_poses=args.validate or 0,
        max_cable_speed_mm_s=args.max_cable_speed), args.out, report=say_now)
    code = flying_exit_code(summary)
    if code:
        validation = summary.get("validation")
        if validation is None:
            print("exit 1: a flight writes no certificate and no validation was run, so "
                  "nothing shows its compensation helps; add --validate N (3 to 500)")
        else:
            print(f"exit 1: the compensation did not reduce the distance error at the "
                  f"validation poses ({validation['compensated']:.4f} mm compensated, "
                  f"{validation['uncompensated']:.4f} mm uncompensated)")
    return code
