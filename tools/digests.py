"""Digests of the station's output files, to show that a refactoring changed no figure.

    python tools/digests.py [--out FILE] [--keep DIR]

Runs `station identify` on the suite's data with the defaults and a set of option
variants (both models, the prior, its scale, the term families, the methods, the losses),
`station certify` of the virtual-cell recording, `station compensate` of a calibration,
and prints one `sha256  name` line per file written. The fields that say when, where and
how long (elapsed_s, station_version, provenance, a certificate's issue time) are removed
first: two runs of the same code give the same lines (checked by running twice).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import re
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CSV = ROOT / "fixtures" / "robotcali" / "robotcali_120.csv"
SIM = ROOT / "recordings" / "sim_irb120_seed0.h5"
REAL_H5 = ROOT / "recordings" / "robotcali_120.h5"

# name -> identify arguments (the data file first)
IDENTIFY = {
    "joints-default": [CSV, "--model", "joints"],
    "cartesian-default": [CSV, "--model", "cartesian"],
    "joints-prior-none": [CSV, "--model", "joints", "--prior", "none"],
    "cartesian-prior-none-terms-none": [CSV, "--model", "cartesian", "--prior", "none",
                                        "--terms", "none"],
    "joints-prior-scale-fixed": [CSV, "--model", "joints", "--prior-scale", "fixed"],
    "joints-terms-none": [CSV, "--model", "joints", "--terms", "none"],
    "joints-terms-backlash": [CSV, "--model", "joints", "--terms", "backlash", "--cv", "3"],
    "joints-lm": [CSV, "--model", "joints", "--method", "lm", "--terms", "none"],
    "joints-slm-huber": [CSV, "--model", "joints", "--method", "slm", "--loss", "huber",
                         "--terms", "none", "--cv", "3"],
    "joints-linear-keep": [CSV, "--model", "joints", "--loss", "linear", "--keep-outliers",
                           "--terms", "none", "--cv", "3"],
    "joints-rbf": [CSV, "--model", "joints", "--method", "rbf", "--cv", "3"],
    "joints-rbf-prior-none": [CSV, "--model", "joints", "--method", "rbf", "--prior", "none",
                              "--cv", "3"],
    "joints-ukf-prior-none": [CSV, "--model", "joints", "--method", "ukf-slm", "--prior", "none",
                              "--terms", "none", "--cv", "3"],
    "joints-lm-prior-none-length-sigma": [CSV, "--model", "joints", "--method", "lm",
                                          "--length-sigma", "0.3", "--cv", "0",
                                          "--terms", "none"],
    "joints-ekf": [CSV, "--model", "joints", "--method", "ekf", "--cv", "2", "--terms", "none"],
    "joints-bas-prior-none": [CSV, "--model", "joints", "--method", "bas", "--prior", "none",
                              "--cv", "0", "--terms", "none"],
    "joints-pso": [CSV, "--model", "joints", "--method", "pso", "--cv", "0", "--terms", "none"],
    "joints-de": [CSV, "--model", "joints", "--method", "de", "--cv", "0", "--terms", "none"],
    "cartesian-ukf": [CSV, "--model", "cartesian", "--method", "ukf", "--cv", "2",
                      "--terms", "none"],
    "sim-default": [SIM],
    "sim-joints-prior-none": [SIM, "--model", "joints", "--prior", "none", "--cv", "3"],
    "real-h5-default": [REAL_H5, "--cv", "3"],
}
# fields that say when, where, how long or with which build: not what
# (a certificate's file_sha256, pdf_sha256 and digest_sha256 cover its calibration's
# elapsed_s or its issue time; the content digest `digest` stays)
VOLATILE = {"elapsed_s", "station_version", "provenance", "issued_utc", "written_at",
            "file_sha256", "pdf_sha256", "digest_sha256"}
VOLATILE_LINE = "written by station"  # Compensated.mod's header: version and time


def strip(doc: object) -> object:
    """`doc` without its volatile fields, at any depth."""
    if isinstance(doc, dict):
        return {k: strip(v) for k, v in doc.items() if k not in VOLATILE}
    if isinstance(doc, list):
        return [strip(v) for v in doc]
    return doc


def digest_text(text: str, work: Path) -> str:
    """sha256 of printed text, the work directory's name as "WORK", the tree's as "ROOT"."""
    text = text.replace(str(work), "WORK").replace(str(ROOT), "ROOT")
    text = re.sub(r"entry \d+", "entry N", text)
    return hashlib.sha256(text.encode()).hexdigest()


def digest_file(path: Path, work: Path) -> str:
    """sha256 of a file without its volatile fields, the work directory's name as "WORK"
    (JSON: any field named in VOLATILE; text: lines with VOLATILE_LINE)."""
    text = path.read_text(encoding="utf-8").replace(str(work), "WORK")
    if path.suffix == ".json":
        text = json.dumps(strip(json.loads(text)), sort_keys=True)
    else:
        text = "".join(line for line in text.splitlines(keepends=True)
                       if VOLATILE_LINE not in line)
    return hashlib.sha256(text.encode()).hexdigest()


def station(*argv: object) -> tuple[int, str]:
    """`station ARGV` in this process: the exit code and what it printed (stdout and
    stderr), its timings ("0.068 s") as "T s"."""
    from station.cli import main

    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(out):
        code = main([str(a) for a in argv])
    return code, re.sub(r"\b\d+(\.\d+)? s\b", "T s", out.getvalue())


def with_outliers(work: Path) -> Path:
    """The RobotCali CSV with a block of gross errors (rows 40-44 +2 mm, row 90 -3 mm),
    so the screening's blocks and warnings are exercised."""
    lines = CSV.read_text(encoding="utf-8").splitlines()
    for row, add in [*((r, 2.0) for r in range(40, 45)), (90, -3.0)]:
        fields = lines[row + 1].split(",")
        fields[-1] = f"{float(fields[-1]) + add:.2f}"
        lines[row + 1] = ",".join(fields)
    path = work / "robotcali_outliers.csv"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def run_all(work: Path) -> list[tuple[str, str]]:
    """(name, sha256) of every file the runs write into `work`."""
    rows = []
    bad = with_outliers(work)
    runs = {**IDENTIFY,
            "outliers-joints-default": [bad, "--model", "joints", "--cv", "3"],
            "outliers-joints-keep": [bad, "--model", "joints", "--keep-outliers", "--cv", "3",
                                     "--terms", "none"],
            "outliers-joints-linear": [bad, "--model", "joints", "--loss", "linear",
                                       "--cv", "3", "--terms", "none"]}
    for name, args in runs.items():
        out = work / f"{name}.json"
        code, printed = station("identify", *args, "--out", out)
        rows.append((f"CAL {name} (exit {code})", digest_file(out, work) if out.exists() else "-"))
        rows.append((f"stdout {name}", digest_text(printed, work)))
    targets = work / "targets.csv"
    targets.write_text("name,q1,q2,q3,q4,q5,q6\n"
                       "p1,10,20,-10,30,40,50\np2,-30,5,15,-20,60,-90\np3,45,-10,30,0,-45,10\n",
                       encoding="utf-8")
    for cal in ("joints-default", "cartesian-default", "joints-rbf"):
        out = work / f"compensate-{cal}"
        code, _ = station("compensate", work / f"{cal}.json", targets, "--out", out)
        for f in sorted(out.glob("*")) if out.exists() else []:
            rows.append((f"compensate {cal}/{f.name} (exit {code})", digest_file(f, work)))
    out = work / "certify"
    code, printed = station("certify", SIM, "--out", out, "--registry", work / "registry.sqlite")
    rows.append(("stdout certify", digest_text(printed, work)))
    for f in sorted(out.glob("*.json")) if out.exists() else []:
        rows.append((f"certify sim/{f.name} (exit {code})", digest_file(f, work)))
    return rows


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="write the lines to this file too")
    parser.add_argument("--keep", type=Path, help="keep the files in this directory")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    with tempfile.TemporaryDirectory() as tmp:
        work = args.keep or Path(tmp)
        work.mkdir(parents=True, exist_ok=True)
        rows = run_all(work)
    text = "".join(f"{digest}  {name}\n" for name, digest in rows)
    print(text, end="")
    if args.out:
        args.out.write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
