"""Exit codes, per command: 0 done, 1 done but fails its criteria, 2 bad input, 3 a bug.

The README's table is the contract: every subcommand is listed there, and each command
answers bad input with 2 and one line. Commands whose "1" needs a long run have it tested
where that run already happens (certify and verify: test_certificate_cli.py; validate:
test_validate_cli.py; compensate: test_compensate_cli.py); collect's 0 in
test_collect_cli.py, its 1 in test_collect_cli.py (Ctrl-C) and test_bad_inputs.py
(attended at end of input); run's 1 shares collect's code path.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

import station.commands.identify
from station.cli import EXIT_BUG, build_parser, main
from tests.cli import ROOT

pytestmark = pytest.mark.system
RECORDING = ROOT / "recordings" / "robotcali_120.h5"


def cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, str]:
    code = main([str(a) for a in args])
    return code, capsys.readouterr().err


def _subcommands() -> list[str]:
    parser = build_parser()
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    return sorted(action.choices)


def test_readme_documents_every_command_and_code() -> None:
    readme = (ROOT / "README.md").read_text()
    section = readme.split("### Exit codes", 1)[1].split("\n## ", 1)[0]
    for code in ("| 0 |", "| 1 |", "| 2 |", "| 3 |"):
        assert code in section
    listed = set(re.findall(r"`([a-z-]+)`", section))
    missing = [c for c in _subcommands() if c not in listed]
    assert not missing, f"README exit-code table lacks {missing}"


@pytest.mark.parametrize("args, needle", [
    (["plan", "--n", "0", "--out", "{tmp}/p.csv"], "--n"),
    (["plan", "--config", "{tmp}/none.toml", "--out", "{tmp}/p.csv"], "no such"),
    (["collect", "--sim", "--plan", "{tmp}/none.csv", "--out", "{tmp}/s.h5"], "no such"),
    (["collect", "--out", "{tmp}/none.h5", "--resume"], "no such session"),
    (["run", "--sim", "--out", "{tmp}/file.txt"], "is a file"),
    (["identify", "{tmp}/none.csv", "--out", "{tmp}/c.json"], "no such"),
    (["evaluate", "{tmp}/none.json", str(RECORDING), "--out", "{tmp}/e.json"], "no such"),
    (["certify", str(RECORDING), "--cv", "1", "--out", "{tmp}/cert"], "--cv"),
    (["verify", "{tmp}/file.txt", str(RECORDING)], "certificate"),
    (["import", "{tmp}/none.csv", "--out", "{tmp}/s.h5"], "no such"),
    (["export", "{tmp}/file.txt", "--out", "{tmp}/s.csv"], "file.txt"),
    (["info", "{tmp}/file.txt"], "file.txt"),
    (["read-indicator", "--port", "{tmp}/no-such-tty"], "no-such-tty"),
    (["read-joints", "--rws", "http://127.0.0.1:9"], "127.0.0.1:9"),
    (["sim", "serve", "--faults", "rws503=x"], "rws503"),
    (["tui", "--config", "{tmp}/none.toml"], "no such"),
    (["compensate", "{tmp}/none.json", "{tmp}/none.csv", "--out", "{tmp}/comp"], "none"),
    (["validate", "{tmp}/none.json", "--sim", "--out", "{tmp}/v.json"], "none.json"),
    (["bench", "speed", "--out-dir", "{tmp}/file.txt/x"], "file.txt"),
    (["check", "--config", "{tmp}/none.toml", "--out", "{tmp}/c.json"], "no such"),
    (["history", "--registry", "{tmp}/file.txt"], "file.txt"),
])
def test_bad_input_is_exit_2_with_one_line(capsys, tmp_path: Path, args: list[str],
                                           needle: str) -> None:
    (tmp_path / "file.txt").write_text("not what the command wants\n")
    code, err = cli(capsys, *(a.format(tmp=tmp_path) for a in args))
    lines = [line for line in err.splitlines() if line.strip()]
    assert code == 2, (code, err)
    assert len(lines) == 1 and lines[0].startswith("station: error: "), err
    assert needle in lines[0], lines[0]


def test_done_is_exit_0(capsys, tmp_path: Path, robotcali_csv: Path) -> None:
    assert cli(capsys, "info", RECORDING)[0] == 0
    assert cli(capsys, "export", RECORDING, "--out", tmp_path / "r.csv")[0] == 0
    assert cli(capsys, "import", tmp_path / "r.csv", "--out", tmp_path / "r.h5")[0] == 0
    code, err = cli(capsys, "identify", tmp_path / "r.h5", "--method", "lm", "--cv", "0",
                    "--out", tmp_path / "c.json")
    assert code == 0, err
    code, err = cli(capsys, "evaluate", tmp_path / "c.json", robotcali_csv,
                    "--out", tmp_path / "e.json")
    assert code == 0, err


def test_a_bug_is_exit_3_not_1(capsys, tmp_path: Path, robotcali_csv: Path,
                               monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(args: object) -> int:
        raise ZeroDivisionError("division by zero")

    monkeypatch.setattr(station.commands.identify, "run", broken)
    code, err = cli(capsys, "identify", robotcali_csv, "--out", tmp_path / "c.json")
    assert code == EXIT_BUG == 3
    assert "Traceback" in err and "internal error (ZeroDivisionError)" in err
