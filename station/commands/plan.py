"""`station plan --out PLAN.csv`: choose identifiable calibration poses (D-optimal).

    station plan [--n 120] [--robot irb120] [--anchor X,Y,Z] [--hook X,Y,Z]
                 [--cable-range MIN,MAX] [--config CELL.toml] [--seed 0] --out PLAN.csv
    station plan --from SESSION.h5|POSES.csv --out PLAN.csv    (measure the same poses again)
    ... [--reference-every N]   (visit the first pose again after every N poses, for drift)
    station plan --target-mm X ...   (the fewest poses whose predicted 3D error is <= X mm)

Prints the plan's condition number beside that of a random plan of the same size, the
motion time of its moves in visiting order (beside the order D-optimal chose them in), and
the whole collection's estimated robot time at the cell's [collect] settings, and the
predicted aligned 3D hook error of the calibration the poses will give
(`station.plan.uncertainty`; --target-mm picks the smallest n that meets a target). A plan
taken --from a file keeps its order and is refused, naming the pose, if a pose or a move
between two would bring the cable closer to a link than [workspace] cable_clearance_mm.
"""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import TYPE_CHECKING

from station import config, inputs
from station import plan as planning
from station import run as steps
from station.errors import StationError
from station.inputs.files import check_output_file
from station.inputs.outputs import add_force_option, refuse_existing
from station.inputs.progress import StageProgress

if TYPE_CHECKING:
    import numpy as np

    from station.config.cell import CellConfig
    from station.plan.design import PlanSettings
    from station.run.plan import Planned, PlanRequest


def _numbers(text: str, count: int, what: str) -> tuple[float, ...]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != count:
        raise StationError(f"{what} must be {count} comma-separated numbers, got {text!r}")
    return values


def register(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "plan",
        help="choose calibration poses (D-optimal) and write a plan CSV",
        description="Choose joint-space poses inside the joint limits, the cable range and "
        "the safe workspace that make the kinematic parameters identifiable.",
    )
    p.add_argument("--n", type=int, default=120, help="number of poses (default 120)")
    p.add_argument("--robot", help="robot definition (default: the cell's, irb120)")
    p.add_argument("--anchor", metavar="X,Y,Z", help="nominal cable anchor, base frame, mm")
    p.add_argument("--hook", metavar="X,Y,Z", help="nominal hook offset, flange frame, mm")
    p.add_argument("--cable-range", metavar="MIN,MAX", help="sensor measuring range, mm")
    p.add_argument("--config", type=Path, metavar="CELL.toml",
                   help="cell configuration for geometry and workspace "
                        "(default: fixtures/cells/sim.toml)")
    p.add_argument("--seed", type=int, default=0, help="candidate pool seed (default 0)")
    p.add_argument("--pool", type=int, default=3000, help="candidate poses (default 3000)")
    p.add_argument("--from", dest="source", type=Path, metavar="FILE",
                   help="take the poses of a plan/RobotCali CSV or a session instead")
    p.add_argument("--reference-every", type=int, metavar="N",
                   help="measure the first pose again after every N poses and at the end "
                        "(reference visits: identification fits the cable-zero drift from them)")
    p.add_argument("--target-mm", type=float, metavar="X",
                   help="choose the fewest poses whose predicted aligned 3D hook error (RMS "
                        "over the reachable workspace) is at most X mm (--n: where to start)")
    p.add_argument("--length-sigma-mm", type=float, metavar="S",
                   help="noise of one pose's cable length for the prediction (default: the "
                        "cell's [sim] sensor noise over [collect] n_samples and flange "
                        "resolution)")
    p.add_argument("--out", type=Path, required=True, help="plan CSV to write")
    p.add_argument("--flying", type=float, metavar="SECONDS",
                   help="a flying path of about SECONDS of readings through D-optimal poses "
                        "(t_s,q1..q6 waypoints; station.plan.flying) instead of poses")
    p.add_argument("--max-cable-speed", type=float, metavar="MM_S",
                   help="the sensor's rated cable speed for --flying (default 1000 mm/s)")
    add_force_option(p, "plan CSV")
    p.set_defaults(run=run)


def request_from_args(args: argparse.Namespace, *, predict: bool) -> PlanRequest:
    """The `station.run.plan.PlanRequest` the options ask for."""
    cable_range = None
    if args.cable_range:
        low, high = _numbers(args.cable_range, 2, "--cable-range")
        if not 0 <= low < high:
            raise StationError(f"--cable-range {args.cable_range}: need 0 <= MIN < MAX")
        cable_range = (low, high)
    return steps.PlanRequest(
        n_poses=args.n, seed=args.seed, pool_size=args.pool, robot=args.robot or None,
        anchor_mm=_numbers(args.anchor, 3, "--anchor") if args.anchor else None,
        hook_mm=_numbers(args.hook, 3, "--hook") if args.hook else None,
        cable_range_mm=cable_range, reference_every=args.reference_every,
        target_mm=args.target_mm, length_sigma_mm=args.length_sigma_mm, predict=predict)


def check_plan_args(args: argparse.Namespace) -> None:
    """The size options within their bounds (station.inputs.bounds) and no option that
    means nothing with the others, before anything is planned or written."""
    bounds = inputs.bounds
    bounds.POSES.check("--n", args.n)
    bounds.POOL.check("--pool", args.pool)
    bounds.FLYING_S.check("--flying", args.flying)
    bounds.MAX_CABLE_SPEED_MM_S.check("--max-cable-speed", args.max_cable_speed)
    bounds.TARGET_MM.check("--target-mm", args.target_mm)
    if args.flying is None and args.max_cable_speed is not None:
        raise StationError("--max-cable-speed needs --flying (a stop-and-go plan's cable "
                           "stands still while it is read)")
    if args.flying is not None:
        for flag, given in (("--target-mm", args.target_mm), ("--from", args.source),
                            ("--reference-every", args.reference_every)):
            if given is not None:
                raise StationError(f"--flying takes no {flag} (its waypoints are planned for "
                                   f"its duration)")


def _run_flying(args: argparse.Namespace, cell: CellConfig) -> int:
    """`station plan --flying SECONDS`: the flying path, and what it keeps to."""
    flying = planning.flying
    speed = (flying.DEFAULT_MAX_CABLE_SPEED_MM_S if args.max_cable_speed is None
             else args.max_cable_speed)
    with StageProgress("planning") as progress:
        plan = flying.make_flying_plan(cell.plan_settings(n=args.n, seed=args.seed),
                                       args.flying, speed, progress=progress)
    flying.write_path(plan.path, args.out)
    c = plan.check
    print(f"flying path: {plan.n_waypoints} D-optimal waypoints, {plan.path.duration_s:.1f} s "
          f"of robot time (approach {plan.approach_s:.1f} s, readings along "
          f"{plan.flying_s:.1f} s), condition number {plan.condition_number:.1f}")
    print(f"cable: up to {c.max_cable_speed_mm_s:.0f} mm/s (the sensor's limit {speed:g}), at "
          f"least {c.min_clearance_mm:.0f} mm from the links (clearance "
          f"{c.required_clearance_mm:g} mm) -> {args.out}")
    return 0


def run(args: argparse.Namespace) -> int:
    check_plan_args(args)
    check_output_file(args.out, "plan CSV")
    refuse_existing([args.out], "plan CSV", force=args.force, record=False)
    cell = config.cell.load_config(args.config)
    if args.flying is not None:
        return _run_flying(args, cell)
    design = planning.design
    request = request_from_args(args, predict=args.source is None)
    if args.source is not None:
        planned = steps.plan_from_file(cell, args.source, request)
        joints, settings = planned.joints_deg, planned.settings
        design.write_plan(joints, args.out)
        cond = design.plan_condition_number(joints, settings)
        print(f"{args.out}: {len(joints)} poses from {args.source}, condition number {cond:.1f}"
              f"{_visits_note(joints)}")
        _print_times(joints, settings, cell)
        return 0
    if args.pool < args.n:
        raise StationError(f"--pool {args.pool} must be at least --n {args.n}")
    with StageProgress("planning") as progress:
        planned = steps.cell_plan(cell, request, progress=progress)
    plan, joints, settings = planned.plan, planned.joints_deg, planned.settings
    design.write_plan(joints, args.out)
    print(f"{args.out}: {len(joints)} poses, {len(plan.base_names)} identifiable parameters"
          f"{_visits_note(joints)}")
    print(f"condition number: {plan.condition_number:.1f} (D-optimal)  "
          f"{plan.random_condition_number:.1f} (random plan of the same size)")
    low, high = design.usable_cable_range_mm(settings)
    print(f"cable length: nominal {low:g}..{high:g} mm, the sensor's "
          f"{settings.cable_range_mm[0]:g}..{settings.cable_range_mm[1]:g} mm less "
          f"{settings.cable_range_margin_mm:g} mm for the geometry's tolerances (3 sigma)")
    for note in plan.dropped:
        print(f"cable clearance: {note}")
    if plan.unordered_motion_time_s is not None:
        print(f"motion time: {plan.motion_time_s:.1f} s in visiting order "
              f"({plan.unordered_motion_time_s:.1f} s in the order D-optimal chose them)")
    _print_times(plan.joints_deg, settings, cell)
    print(_prediction_line(planned))
    return 0


def _prediction_line(planned: Planned) -> str:
    p = planned.prediction
    return (f"predicted aligned 3D error: {planned.predicted_mm:.4f} mm RMS over the "
            f"reachable workspace (cartesian model, sigma_L {p.length_sigma_mm:.4f} mm: "
            f"{p.source}; flange readout {p.readout_mm:.4f} mm)")


def _print_times(joints: np.ndarray, settings: PlanSettings, cell: CellConfig) -> None:
    estimate = planning.design.estimate_robot_time(joints, settings, cell.collect_settings())
    print(f"estimated robot time: {estimate.describe()}")


def _visits_note(joints: np.ndarray) -> str:
    visits = int(planning.reference.reference_rows(joints).sum())
    return f" ({visits} of them visits of the reference pose 0)" if visits else ""
