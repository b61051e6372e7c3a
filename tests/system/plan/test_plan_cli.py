"""`station plan` in-process through the CLI: the estimates it prints, --target-mm, and a
given plan refused for its cable clearance."""

from __future__ import annotations

import re

import numpy as np
import pytest

from station.cli import main
from station.plan.design import read_plan, write_plan
from tests.unit.plan.test_plan_clearance import THROUGH_LINK_3

pytestmark = pytest.mark.system


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_target_mm_picks_the_fewest_poses_that_meet_it(tmp_path, capsys):
    code, out, _ = _run(capsys, "plan", "--n", "28", "--out", tmp_path / "a.csv")
    assert code == 0
    predicted = float(re.search(r"predicted aligned 3D error: ([0-9.]+) mm", out).group(1))
    assert re.search(r"motion time: [0-9.]+ s in visiting order", out)
    assert re.search(r"estimated robot time: [0-9]+ s", out)
    # a target just above the 28-pose prediction: 28 poses or fewer, and it is met
    code, out, _ = _run(capsys, "plan", "--n", "28", "--target-mm", predicted * 1.02,
                        "--out", tmp_path / "b.csv")
    assert code == 0
    n = read_plan(tmp_path / "b.csv").shape[0]
    assert 26 <= n <= 28
    met = float(re.search(r"predicted aligned 3D error: ([0-9.]+) mm", out).group(1))
    assert met <= predicted * 1.02


def test_a_given_plan_through_link_3_is_refused_naming_the_pose(tmp_path, capsys):
    plan = np.array([[0.0, 20, 0, 0, 40, 0], THROUGH_LINK_3, [20.0, 20, 0, 0, 40, 0]])
    write_plan(plan, tmp_path / "given.csv")
    code, _, err = _run(capsys, "plan", "--from", tmp_path / "given.csv",
                        "--out", tmp_path / "out.csv")
    assert code == 2 and "pose 1" in err and "link 3" in err and len(err.splitlines()) == 1
    assert not (tmp_path / "out.csv").exists()
    code, _, err = _run(capsys, "collect", "--plan", tmp_path / "given.csv", "--sim",
                        "--unattended", "--out", tmp_path / "s.h5")
    assert code == 2 and "pose 1" in err and "link 3" in err
    assert not (tmp_path / "s.h5").exists()
