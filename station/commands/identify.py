"""`station identify DATA --out CAL.json`: identify the robot's kinematic errors."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

from station import inputs, model
from station import run as steps
from station.errors import StationError
from station.identify import DEFAULT_METHOD, METHODS
from station.identify.settings import Prior, PriorScale, Settings, TermChoice
from station.inputs.files import check_output_file
from station.inputs.outputs import add_force_option, refuse_existing
from station.model.choices import MODEL_HELP, MODELS

if TYPE_CHECKING:
    from station.run.identify import IdentifyRequest


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "identify",
        help="identify kinematic parameters from measured poses (CSV or HDF5 session)",
        description="Identify the robot's kinematic parameter errors from cable lengths.",
    )
    parser.add_argument("data", type=Path, help="RobotCali-layout CSV or station HDF5 session")
    parser.add_argument(
        "--method",
        default=DEFAULT_METHOD,
        choices=METHODS,
        metavar="METHOD",
        help=f"estimator: {', '.join(METHODS)} (default {DEFAULT_METHOD})",
    )
    parser.add_argument("--model", choices=MODELS, help=MODEL_HELP)
    parser.add_argument(
        "--cv",
        type=int,
        default=10,
        metavar="K",
        help="k-fold cross-validation folds, 0 to skip (default 10)",
    )
    parser.add_argument(
        "--seed", type=int, default=0, help="seed for CV folds and stochastic methods"
    )
    parser.add_argument("--robot", help="robot definition (key or TOML path; default: the "
                        "session's cell, else irb120)")
    parser.add_argument(
        "--hook",
        metavar="X,Y,Z",
        help="nominal cable hook offset in the flange frame, mm (default: the session's cell "
        "[geometry] hook_mm, else 0,0,0)",
    )
    parser.add_argument(
        "--prior",
        default="tolerance",
        choices=("tolerance", "none"),
        help="tolerance (default): MAP estimation with the robot's [tolerances] and the cell's "
        "geometry sigmas as a Gaussian prior; none: unregularised least squares on the "
        "numerical base set (the paper's method)",
    )
    _add_term_options(parser)
    parser.add_argument(
        "--length-sigma",
        type=float,
        metavar="MM",
        help="cable-length sigma that weighs the data against the prior, mm (default: "
        "estimated from the residuals)",
    )
    for name, what in (("anchor", "cable anchor"), ("hook", "hook offset"),
                       ("cable-zero", "cable zero")):
        parser.add_argument(
            f"--{name}-sigma",
            type=float,
            metavar="MM",
            help=f"prior 1-sigma of the configured {what}, mm (default: the session's cell "
            "[geometry], else 50: not known)",
        )
    parser.add_argument(
        "--loss",
        default="tukey",
        choices=("tukey", "huber", "linear"),
        help="tukey (default): robust M-estimate by IRLS (Huber, then Tukey's biweight), "
        "outliers get weight 0; huber: Huber's loss only; linear: the plain fit, flagged "
        "outliers excluded and the fit rerun (the paper's method)",
    )
    parser.add_argument(
        "--keep-outliers",
        action="store_true",
        help="report outliers but do not exclude or down-weight them (a plain fit)",
    )
    parser.add_argument("--out", type=Path, required=True, help="calibration JSON to write")
    add_force_option(parser, "CAL.json")
    parser.set_defaults(run=run)


def _add_term_options(parser: argparse.ArgumentParser) -> None:
    """--terms, --prior-scale, --sensor-sigma: the model's terms, the prior's scale and the
    sensor figure of the adequacy test (station.model.terms, station.identify)."""
    parser.add_argument(
        "--terms",
        default="auto",
        metavar="auto|none|LIST",
        help="non-geometric terms of the model: auto (default: each family the data support, "
        "by the evidence), none (geometric only), or a list of compliance, backlash, scale, "
        "exit",
    )
    parser.add_argument(
        "--prior-scale",
        choices=("evidence", "fixed"),
        help="evidence (default): the prior's scale per kind (DH lengths, DH angles, each term "
        "family) chosen by the data (type-II maximum likelihood); fixed: the tolerances as "
        "they are (with --prior tolerance only)",
    )
    parser.add_argument(
        "--sensor-sigma",
        type=float,
        metavar="MM",
        help="noise of one pose's cable length for the adequacy test, mm (default: a "
        "session's repeated readings; a CSV has none)",
    )


def parse_triple(text: str, what: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != 3:
        raise StationError(f"{what} must be three comma-separated numbers, got {text!r}")
    return values  # type: ignore[return-value]


def request_from_args(args: argparse.Namespace) -> IdentifyRequest:
    """The `station.run.identify.IdentifyRequest` the options ask for."""
    hook = None if args.hook is None else parse_triple(args.hook, "--hook")
    for flag, value in (("--anchor-sigma", args.anchor_sigma), ("--hook-sigma", args.hook_sigma),
                        ("--cable-zero-sigma", args.cable_zero_sigma)):
        if value is not None and not value > 0:
            raise StationError(f"{flag} must be > 0 mm, got {value:g}")
    terms = TermChoice.parse(args.terms)
    prior = Prior(args.prior)
    if args.prior_scale is not None and prior is Prior.NONE:
        raise StationError(f"--prior-scale {args.prior_scale}: the prior's scale needs a prior "
                           f"(--prior tolerance); --prior none has none")
    if args.sensor_sigma is not None and not args.sensor_sigma > 0:
        raise StationError(f"--sensor-sigma must be > 0 mm, got {args.sensor_sigma:g}")
    fit = Settings(method=args.method, cv_folds=args.cv, seed=args.seed, prior=prior,
                   loss=args.loss, exclude_outliers=not args.keep_outliers,
                   length_sigma_mm=args.length_sigma, terms=terms,
                   prior_scale=PriorScale(args.prior_scale or PriorScale.EVIDENCE))
    return steps.IdentifyRequest(fit, model=args.model, robot=args.robot, hook_mm=hook,
                                 anchor_sigma_mm=args.anchor_sigma,
                                 hook_sigma_mm=args.hook_sigma,
                                 cable_zero_sigma_mm=args.cable_zero_sigma,
                                 sensor_sigma_mm=args.sensor_sigma)


def run(args: argparse.Namespace) -> int:
    kind = inputs.kinds.USES["identify DATA"].require(args.data)
    check_output_file(args.out, "calibration JSON")
    refuse_existing([args.out], "calibration JSON", force=args.force, record=False)
    if kind is inputs.kinds.Kind.FLIGHT and args.method == "ukf-slm":
        print("note: a flight is identified with slm (its readings are a stream, not poses "
              "for the UKF's one update per pose)", file=sys.stderr)
    identified = steps.identify_session(args.data, request_from_args(args), out=args.out)
    print(f"geometry: {identified.geometry.describe()}")
    if identified.note:
        print(identified.note)
    model.report.print_calibration(identified.calibration, source=str(args.data))
    print(f"wrote {args.out}")
    return 0
