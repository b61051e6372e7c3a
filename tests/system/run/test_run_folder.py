"""A run folder is a record (station.inputs.run_folder): a used one is refused or archived,
one run per folder, nothing left behind on bad input, and the registry checked before any
device starts."""

from __future__ import annotations

import json
import shutil

import pytest

from station.cli import main
from station.errors import StationError
from station.inputs.run_folder import claim_run_folder
from tests.kinds import RECORDING


def used_run(folder):
    folder.mkdir()
    shutil.copyfile(RECORDING, folder / "session.h5")
    (folder / "run-summary.json").write_text(json.dumps({"seed": 0}))
    (folder / "validation.json").write_text("{}")
    return folder


def one_line(capsys) -> str:
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert len(lines) == 1, lines
    return lines[0]


@pytest.mark.parametrize("flying", [False, True], ids=["stop-and-go", "flying"])
def test_run_into_a_used_folder_is_exit_2_and_changes_nothing(flying, tmp_path, capsys):
    out = used_run(tmp_path / "run")
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    args = ["run", "--sim", "--out", str(out)] + (["--flying", "10"] if flying else ["--n", "30"])
    assert main(args) == 2
    assert "holds an earlier run" in one_line(capsys)
    assert {p.name: p.read_bytes() for p in out.iterdir()} == before


def test_force_archives_the_earlier_run(tmp_path):
    out = used_run(tmp_path / "run")
    with claim_run_folder(out, force=True) as claimed:
        assert sorted(p.name for p in out.iterdir()) == ["archived"]
        moved = claimed.archived[0][1].parent
        assert sorted(p.name for p in moved.iterdir()) == ["run-summary.json", "session.h5",
                                                          "validation.json"]


def test_a_second_run_on_one_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "run"
    with claim_run_folder(out):
        assert main(["run", "--sim", "--n", "30", "--out", str(out)]) == 2
        assert "another station run is writing into this folder" in one_line(capsys)
        with pytest.raises(StationError, match="another station run"), claim_run_folder(out):
            pass


@pytest.mark.parametrize("args, words", [
    (["--flying", "-5"], "must be > 0"),
    (["--faults", "bogus=1"], "unknown fault 'bogus'"),
    (["--flying", "5", "--resume"], "no flying collection to resume"),
    (["--validate", "0"], "at least 3"),
    (["--max-cable-speed", "100"], "--max-cable-speed needs --flying"),
    (["--clock-offset", "none"], "--clock-offset needs --flying"),
    (["--flying", "10", "--n", "30"], "--flying takes no --n"),
    (["--flying", "10", "--operator", "W"], "--flying takes no --operator"),
])
def test_bad_input_leaves_nothing_behind(args, words, tmp_path, capsys):
    out = tmp_path / "missing"
    assert main(["run", "--sim", *args, "--out", str(out)]) == 2
    assert words in one_line(capsys)
    assert not out.exists()


def test_a_registry_in_a_missing_folder_is_refused_before_the_cell_starts(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["run", "--sim", "--operator", "W", "--n", "30", "--registry",
                 str(tmp_path / "no" / "such" / "reg.sqlite"), "--out", str(out)]) == 2
    assert "does not exist" in one_line(capsys)
    assert not out.exists()


def test_certify_with_a_registry_that_refuses_a_write_writes_nothing(kinds, tmp_path, capsys):
    from station.inputs.kinds import Kind

    bad = tmp_path / "reg.sqlite"
    bad.write_text("not a database\n" * 100)
    out = tmp_path / "cert"
    assert main(["certify", str(RECORDING), "--cal", str(kinds[Kind.CALIBRATION]), "--cv", "2",
                 "--registry", str(bad), "--out", str(out)]) == 2
    assert "registry" in one_line(capsys)
    assert not out.exists()
