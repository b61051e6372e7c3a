"""`station certify SESSION.h5 --out DIR` and `station verify DIR/certificate.json SESSION.h5`.

certify writes DIR/certificate.pdf, DIR/certificate.json and DIR/calibration.json
(station.certificate) and exits 0 on PASS, 1 on FAIL or INCOMPLETE (station.certificate.
verdict), 2 on bad input; verify reruns the identification the certificate records and
exits 0 when every figure matches, 1 with one line per difference, 2 for a malformed
certificate or unreadable session.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from station import certificate, inputs
from station import run as steps
from station.commands.history import add_registry_option
from station.commands.identify import parse_triple
from station.errors import StationError
from station.identify import METHODS
from station.inputs.files import check_output_dir
from station.inputs.outputs import archived_line
from station.inputs.progress import StageProgress
from station.model.choices import MODEL_HELP, MODELS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "certify",
        help="identify from a session and write certificate.pdf and certificate.json",
        description="Write DIR/certificate.pdf and DIR/certificate.json for a session: "
        "identity, provenance (session SHA-256), method, results with cross-validation, "
        "parameter deviations with sigma, plots, and a verdict on stated rules (identity, "
        "parameters within 5 prior sigmas, cross-validated RMSE, validation). Exit 0 PASS, "
        "1 FAIL or INCOMPLETE, 2 bad input.",
    )
    parser.add_argument("session", type=Path, metavar="SESSION.h5", help="station session file")
    parser.add_argument(
        "--cal",
        type=Path,
        metavar="CAL.json",
        help="certify this calibration (station identify --out) instead of identifying; it "
        "must have been made from this session's poses (its method, model and hook are "
        "used; give the --cv and --seed it was made with)",
    )
    parser.add_argument("--method", default="ukf-slm", choices=METHODS, metavar="METHOD",
                        help=f"estimator: {', '.join(METHODS)} (default ukf-slm)")
    parser.add_argument("--model", choices=MODELS, help=MODEL_HELP)
    parser.add_argument("--cv", type=int, default=10, metavar="K",
                        help="k-fold cross-validation folds, at least 2 (default 10)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the CV folds (default 0)")
    parser.add_argument("--robot", help="robot definition (default: the session's cell, "
                        "else irb120)")
    parser.add_argument("--hook", metavar="X,Y,Z",
                        help="nominal cable hook offset on the flange, mm (default: the "
                        "session's cell [geometry] hook_mm, else 0,0,0)")
    parser.add_argument("--prior", default="tolerance", choices=("tolerance", "none"),
                        help="tolerance (default): MAP with the robot's tolerances as the "
                        "prior; none: unregularised (the paper's method; its implausible "
                        "parameters fail the verdict)")
    parser.add_argument("--accept-rmse", type=float, default=0.3, metavar="MM",
                        help="acceptance threshold on the cross-validated RMSE, mm (default 0.3)")
    parser.add_argument("--allow-incomplete", action="store_true",
                        help="certify a session that was not closed complete")
    parser.add_argument("--force", action="store_true",
                        help="a certificate already in DIR is moved into DIR/archived/<UTC "
                        "time>/ first (without it, DIR holding one is exit 2: a certificate "
                        "is never replaced)")
    parser.add_argument("--out", type=Path, required=True, metavar="DIR",
                        help="directory for certificate.pdf and certificate.json")
    add_registry_option(parser)
    parser.add_argument("--operator", default="", metavar="NAME",
                        help="who collected the session, for a session that records no "
                        "operator (the certificate says it was added at certification)")
    parser.add_argument("--validation", type=Path, metavar="V.h5",
                        help="a validation session of this calibration (station validate): "
                        "its before/after figures go into the certificate and its verdict")
    parser.set_defaults(run=run_certify)

    verify = subparsers.add_parser(
        "verify",
        help="check a certificate against its session (exit 0 match, 1 differs, 2 bad input)",
        description="Recompute the session's SHA-256 and every figure of the certificate by "
        "rerunning the recorded identification; print one line per difference.",
    )
    verify.add_argument("certificate", type=Path, metavar="certificate.json")
    verify.add_argument("session", type=Path, metavar="SESSION.h5")
    verify.add_argument("--validation", type=Path, metavar="V.h5",
                        help="the certificate's validation session: its section is recomputed "
                        "too (without it, the section is taken as recorded)")
    verify.set_defaults(run=run_verify)


def run_certify(args: argparse.Namespace) -> int:
    inputs.kinds.require_kinds(("certify SESSION", args.session),
                               ("certify --validation", args.validation),
                               ("certify --cal", args.cal))
    if args.cv < 2:
        raise StationError("--cv must be at least 2: the verdict is on the cross-validated RMSE")
    inputs.bounds.CV_FOLDS.check("--cv", args.cv)
    check_output_dir(args.out, "certificate")
    hook = None if args.hook is None else parse_triple(args.hook, "--hook")
    identify = steps.IdentifyRequest(method=args.method, model=args.model, cv_folds=args.cv,
                                     seed=args.seed, prior=args.prior, robot=args.robot,
                                     hook_mm=hook)
    with StageProgress("certify", "identifying the parameters from the session",
                       say=_say_now):  # with the verdict: stderr keeps to errors
        certified = steps.certify_session(args.session, steps.CertifyRequest(
            identify=identify, calibration_path=args.cal, accept_rmse_mm=args.accept_rmse,
            allow_incomplete=args.allow_incomplete, overwrite=args.force,
            registry=args.registry, validation_session=args.validation,
            operator=args.operator), args.out)
    issued = certified.issued
    if certified.warning:
        print(certified.warning, file=sys.stderr)
    if certified.geometry is not None:
        print(f"geometry: {certified.geometry.describe()}")
    if certified.note:
        print(certified.note)
    for line in certificate.verdict.verdict_report(issued.certificate):
        print(line)
    if issued.archived:
        print(archived_line(issued.archived, f"certificate {issued.archived_id}".strip()))
    print(f"wrote {issued.pdf_path}")
    print(f"wrote {issued.json_path}")
    print(f"wrote {issued.calibration_path}")
    print(f"recorded in the history: {issued.registry_shown}")
    return issued.exit_code


def _say_now(line: str) -> None:
    print(line, flush=True)


def run_verify(args: argparse.Namespace) -> int:
    inputs.kinds.require_kinds(("verify CERTIFICATE", args.certificate),
                               ("verify SESSION", args.session),
                               ("verify --validation", args.validation))
    result = certificate.verify_certificate(args.certificate, args.session,
                                            validation_session=args.validation)
    for note in result.notes:
        print(f"note: {note}", file=sys.stderr)
    if result.ok:
        print(f"certificate {result.certificate_id} matches {args.session}: session SHA-256 and "
              f"{result.figures_compared} figures recomputed")
        return 0
    for line in result.differences:
        print(f"DIFFERS {line}")
    print(f"certificate {result.certificate_id} does NOT match {args.session}: "
          f"{len(result.differences)} difference(s)")
    return 1
