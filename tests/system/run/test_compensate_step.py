"""The compensate step of the run layer (`station.run.compensate`): the preview the TUI
shows before anything is written, the files it writes (those of `station compensate`),
and the validation poses as targets."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from station.errors import StationError
from station.run.compensate import (
    compensate_targets,
    free_output_dir,
    write_compensation,
    write_joint_targets,
)
from tests.cli import station
from tests.compensation import write_truth_calibration
from tests.system.validate.test_validate_cli import _envelope

pytestmark = pytest.mark.system

TARGETS = ("name,q1,q2,q3,q4,q5,q6\nhome,0,0,0,0,30,0\np10,10,20,-30,40,-50,60\n"
           "far,0,0,0,0,30,500\n")


@pytest.fixture
def cal(tmp_path: Path) -> Path:
    return write_truth_calibration(tmp_path / "cal.json", seed=0, envelope=_envelope())


def test_preview_says_per_target_what_the_files_will_say(tmp_path, cal):
    targets = tmp_path / "t.csv"
    targets.write_text(TARGETS, encoding="utf-8")
    preview = compensate_targets(cal, targets, "hook")
    rows = {r.name: r for r in preview.targets}
    assert list(rows) == ["home", "p10", "far"]
    assert rows["home"].compensated and 0.05 < rows["home"].correction_mm < 5
    assert 0 < rows["home"].max_correction_deg < 1
    assert rows["far"].status == "outside_limits" and not rows["far"].compensated
    assert "joint limits" in rows["far"].reason and "q6=500" in rows["far"].reason
    assert rows["far"].correction_mm > 0  # computed, but not offered to the controller
    assert all(r.in_envelope in (True, False) for r in rows.values())
    assert preview.n_compensated == 2 and preview.exit_code == 1
    assert not (tmp_path / "out").exists()  # a preview writes nothing


def test_written_files_are_the_clis(tmp_path, cal):
    targets = tmp_path / "t.csv"
    targets.write_text(TARGETS, encoding="utf-8")
    preview = compensate_targets(cal, targets, "hook")
    written = write_compensation(preview, tmp_path / "step")
    assert [p.name for p in written] == ["compensated.csv", "Compensated.mod",
                                         "compensation.json"]
    result = station("compensate", cal, targets, "--out", tmp_path / "cli", "--tool", "hook")
    assert result.returncode == 1  # "far" could not be compensated
    assert (tmp_path / "step/compensated.csv").read_text() == \
        (tmp_path / "cli/compensated.csv").read_text()

    def without_date(path: Path) -> list[str]:
        return [line for line in path.read_text().splitlines() if "UTC" not in line]

    assert without_date(tmp_path / "step/Compensated.mod") == \
        without_date(tmp_path / "cli/Compensated.mod")


def test_validation_poses_become_a_targets_file(tmp_path, cal):
    joints = np.array([[1.5, -20.25, 30.0, 0.0, 45.0, 10.0], [0.1, 0.2, 0.3, 0.4, 30.5, 0.6]])
    path = write_joint_targets(tmp_path / "val.csv", joints)
    text = path.read_text().splitlines()
    assert text[0] == "name,q1,q2,q3,q4,q5,q6" and text[1].startswith("val_1,1.5,-20.25")
    preview = compensate_targets(cal, path)
    assert [t.name for t in preview.targets] == ["val_1", "val_2"]
    assert np.array_equal(preview.compensation.targets.joints_deg, joints)


def test_a_new_output_folder_never_replaces_an_earlier_one(tmp_path):
    base = tmp_path / "S.compensation"
    assert free_output_dir(base) == base
    base.mkdir()
    assert free_output_dir(base) == base  # empty: used
    (base / "compensated.csv").write_text("x")
    assert free_output_dir(base) == tmp_path / "S.compensation-2"


def test_bad_input_is_refused_before_anything_is_solved(tmp_path, cal):
    targets = tmp_path / "t.csv"
    targets.write_text("a,b\n1,2\n", encoding="utf-8")
    with pytest.raises(StationError, match="neither target layout"):
        compensate_targets(cal, targets)
    with pytest.raises(StationError, match="--tool"):
        good = tmp_path / "g.csv"
        good.write_text(TARGETS, encoding="utf-8")
        compensate_targets(cal, good, "1,2")
