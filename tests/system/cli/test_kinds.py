"""Every command's file argument given every kind of file it cannot use: exit 2 before any
work, one line naming the kind (station.inputs.kinds.USES, the one table both the commands
and this test read)."""

from __future__ import annotations

import argparse
from pathlib import Path

import pytest

from station.cli import build_parser, main
from station.inputs.kinds import USES, Kind, detect

# Path arguments that are not a record read by the command (outputs, cell files, plans).
NOT_RECORDS = {
    "certify --out", "check --config", "check --out", "check --plot", "collect --plan",
    "collect --out", "collect --config", "run --out", "run --config", "compensate TARGETS",
    "compensate --out", "evaluate --out", "history --config", "history --export",
    "identify --out", "plan --config", "plan --from", "plan --out", "import --out",
    "export --out", "tui --config", "tui --sessions-dir", "validate --config",
    "validate --out", "validate --session", "urdf --out",
}


def argv(use: str, path: Path, kinds: dict[Kind, Path], out: Path) -> list[str]:
    """The command line that gives `path` as `use`'s argument (the others of the right kind)."""
    s, cal = kinds[Kind.CALIBRATION_SESSION], kinds[Kind.CALIBRATION]
    cert, csv = kinds[Kind.CERTIFICATE], kinds[Kind.CSV]
    lines = {
        "info SESSION": ["info", path],
        "export SESSION": ["export", path, "--out", out / "x.csv"],
        "import CSV": ["import", path, "--out", out / "x.h5"],
        "identify DATA": ["identify", path, "--out", out / "c.json"],
        "certify SESSION": ["certify", path, "--out", out / "cert"],
        "certify --validation": ["certify", s, "--validation", path, "--out", out / "cert"],
        "certify --cal": ["certify", s, "--cal", path, "--out", out / "cert"],
        "verify CERTIFICATE": ["verify", path, s],
        "verify SESSION": ["verify", cert, path],
        "verify --validation": ["verify", cert, s, "--validation", path],
        "evaluate CALIBRATION": ["evaluate", path, s, "--out", out / "e.json"],
        "evaluate DATA": ["evaluate", cal, path, "--out", out / "e.json"],
        "validate CALIBRATION": ["validate", "--sim", path, "--out", out / "v.json"],
        "check --cal": ["check", "--sim", "--cal", path, "--out", out / "k.json"],
        "compensate CALIBRATION": ["compensate", path, csv, "--out", out / "comp"],
        "urdf CALIBRATION": ["urdf", path, "--out", out / "robot.urdf"],
    }
    return [str(a) for a in lines[use]]


CASES = [(use, kind) for use in USES for kind in Kind
         if kind not in USES[use].accepted and kind not in (Kind.MISSING, Kind.OTHER,
                                                            Kind.OTHER_HDF5)]


def test_every_record_argument_is_in_the_table() -> None:
    """A new command (or argument) that reads a file must say which kinds it takes."""
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    found = {f"{name} {a.option_strings[0] if a.option_strings else a.dest.upper()}"
             for name, p in sub.choices.items() for a in p._actions if a.type is Path}
    assert found - NOT_RECORDS == set(USES), found - NOT_RECORDS ^ set(USES)


def test_each_fixture_is_its_kind(kinds) -> None:
    assert {kind: detect(path) for kind, path in kinds.items()} == {k: k for k in kinds}


@pytest.mark.parametrize(("use", "kind"), CASES, ids=[f"{u}-{k.name}" for u, k in CASES])
def test_wrong_kind_is_refused_before_any_work(use, kind, kinds, tmp_path, capsys) -> None:
    code = main(argv(use, kinds[kind], kinds, tmp_path))
    err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert code == 2, err
    assert len(err) == 1 and f"this is {kind}" in err[0], err
    assert list(tmp_path.iterdir()) == []  # nothing written


def test_info_describes_a_flight(kinds, capsys) -> None:
    assert main(["info", str(kinds[Kind.FLIGHT])]) == 0
    out = capsys.readouterr().out
    assert "a flight" in out and "500 EGM samples over 2.0 s" in out and "250 cable readings" in out


@pytest.mark.parametrize("kind", [Kind.VALIDATION_SESSION, Kind.CHECK_SESSION])
def test_info_names_the_purpose(kind, kinds, capsys) -> None:
    assert main(["info", str(kinds[kind])]) == 0
    assert f"purpose    {kind.name.split('_')[0].lower()}" in capsys.readouterr().out
