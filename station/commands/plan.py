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
import dataclasses
from pathlib import Path

from station.errors import StationError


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
    p.set_defaults(run=run)


def run(args: argparse.Namespace) -> int:
    from station.config.cell import load_config
    from station.inputs.files import check_output_file
    from station.plan.design import (
        check_plan_clearance,
        make_plan,
        plan_condition_number,
        read_plan,
        usable_cable_range_mm,
        write_plan,
    )

    check_output_file(args.out, "plan CSV")
    config = load_config(args.config)
    settings = config.plan_settings(n=args.n, seed=args.seed)
    changes: dict = {"pool_size": args.pool}
    if args.robot:
        changes["robot"] = args.robot
    if args.anchor:
        changes["anchor_mm"] = _numbers(args.anchor, 3, "--anchor")
    if args.hook:
        changes["hook_mm"] = _numbers(args.hook, 3, "--hook")
    if args.cable_range:
        low, high = _numbers(args.cable_range, 2, "--cable-range")
        if not 0 <= low < high:
            raise StationError(f"--cable-range {args.cable_range}: need 0 <= MIN < MAX")
        changes["cable_range_mm"] = (low, high)
    settings = dataclasses.replace(settings, **changes)
    if args.reference_every is not None and args.reference_every < 1:
        raise StationError(f"--reference-every {args.reference_every}: must be at least 1")
    if args.source is not None:
        joints = _with_references(read_plan(args.source, settings.robot), args.reference_every,
                                  settings)
        check_plan_clearance(joints, settings, str(args.source))
        write_plan(joints, args.out)
        cond = plan_condition_number(joints, settings)
        print(f"{args.out}: {len(joints)} poses from {args.source}, condition number {cond:.1f}"
              f"{_visits_note(joints)}")
        _print_times(joints, settings, config)
        return 0
    if args.pool < args.n:
        raise StationError(f"--pool {args.pool} must be at least --n {args.n}")
    predictor = _Predictor(config, settings, args.length_sigma_mm)
    if args.target_mm is not None:
        plan = _plan_for_target(settings, predictor, args.target_mm)
    else:
        plan = make_plan(settings)
    joints = _with_references(plan.joints_deg, args.reference_every, settings)  # after ordering
    write_plan(joints, args.out)
    print(f"{args.out}: {len(joints)} poses, {len(plan.base_names)} identifiable parameters"
          f"{_visits_note(joints)}")
    print(f"condition number: {plan.condition_number:.1f} (D-optimal)  "
          f"{plan.random_condition_number:.1f} (random plan of the same size)")
    low, high = usable_cable_range_mm(settings)
    print(f"cable length: nominal {low:g}..{high:g} mm, the sensor's "
          f"{settings.cable_range_mm[0]:g}..{settings.cable_range_mm[1]:g} mm less "
          f"{settings.cable_range_margin_mm:g} mm for the geometry's tolerances (3 sigma)")
    for note in plan.dropped:
        print(f"cable clearance: {note}")
    if plan.unordered_motion_time_s is not None:
        print(f"motion time: {plan.motion_time_s:.1f} s in visiting order "
              f"({plan.unordered_motion_time_s:.1f} s in the order D-optimal chose them)")
    _print_times(plan.joints_deg, settings, config)
    print(predictor.describe(plan.joints_deg))
    return 0


class _Predictor:
    """The predicted aligned 3D error of a plan's poses at the cell's noise and prior."""

    def __init__(self, config, settings, length_sigma_mm: float | None) -> None:
        from station.identify.prior import GeometrySigma
        from station.plan.uncertainty import length_sigma_mm as cell_sigma
        from station.plan.uncertainty import readout_sigma_mm, workspace_poses

        if length_sigma_mm is not None and not length_sigma_mm > 0:
            raise StationError(f"--length-sigma-mm {length_sigma_mm:g} must be > 0")
        self.settings = settings
        self.source = "given"
        if length_sigma_mm is None:
            s = config.sim
            length_sigma_mm = cell_sigma(s.length_noise_mm, config.collect.n_samples,
                                         s.flange_resolution_mm)
            self.source = (f"{s.length_noise_mm:g} mm sensor noise over "
                           f"{config.collect.n_samples} samples, {s.flange_resolution_mm:g} mm "
                           f"flange resolution")
        self.length_sigma_mm = float(length_sigma_mm)
        self.readout_mm = readout_sigma_mm(config.sim.flange_resolution_mm)
        self.geometry = GeometrySigma.from_geometry(config.geometry)
        self.workspace = workspace_poses(settings)

    def sigma_mm(self, joints) -> float:
        from station.plan.uncertainty import predicted_position_sigma_mm

        return predicted_position_sigma_mm(joints, self.settings,
                                           length_sigma=self.length_sigma_mm,
                                           geometry_sigma=self.geometry,
                                           workspace_deg=self.workspace,
                                           readout_sigma=self.readout_mm)

    def describe(self, joints) -> str:
        return (f"predicted aligned 3D error: {self.sigma_mm(joints):.4f} mm RMS over the "
                f"reachable workspace (cartesian model, sigma_L {self.length_sigma_mm:.4f} mm: "
                f"{self.source}; flange readout {self.readout_mm:.4f} mm)")


MAX_TARGET_POSES = 480


def _plan_for_target(settings, predictor: _Predictor, target_mm: float):
    """The plan of the fewest poses whose prediction meets target_mm (bisection over n; the
    prediction falls with n)."""
    from station.plan.design import make_plan

    if not target_mm > 0:
        raise StationError(f"--target-mm {target_mm:g} must be > 0")
    plans: dict[int, object] = {}

    def meets(n: int) -> bool:
        plans[n] = make_plan(dataclasses.replace(settings, n=n,
                                                 pool_size=max(settings.pool_size, 4 * n)))
        return predictor.sigma_mm(plans[n].joints_deg) <= target_mm

    low, high = 25, max(settings.n, 26)  # a plan needs more poses than its 25 base parameters
    while not meets(high):
        if high >= MAX_TARGET_POSES:
            raise StationError(
                f"--target-mm {target_mm:g}: even {high} poses predict "
                f"{predictor.sigma_mm(plans[high].joints_deg):.4f} mm; lower the cable noise "
                f"or accept a larger error")
        low, high = high, min(2 * high, MAX_TARGET_POSES)
    while high - low > 1:
        middle = (low + high) // 2
        if meets(middle):
            high = middle
        else:
            low = middle
    return plans[high]


def _print_times(joints, settings, config) -> None:
    from station.plan.design import estimate_robot_time

    estimate = estimate_robot_time(joints, settings, config.collect_settings())
    print(f"estimated robot time: {estimate.describe()}")


def _with_references(joints, every: int | None, settings):
    from station.plan.reference import with_reference_visits

    return joints if every is None else with_reference_visits(joints, every, settings)


def _visits_note(joints) -> str:
    from station.plan.reference import reference_rows

    visits = int(reference_rows(joints).sum())
    return f" ({visits} of them visits of the reference pose 0)" if visits else ""
