"""`station plan --flying SECONDS` through the CLI: the path it writes keeps to its own
printed figures, and a bad duration or an unreachable cable speed is one line, exit 2."""

from __future__ import annotations

import re

import numpy as np
import pytest

from station.cli import main

pytestmark = pytest.mark.system


def _run(capsys, *args) -> tuple[int, str, str]:
    code = main([str(a) for a in args])
    out = capsys.readouterr()
    return code, out.out, out.err


def test_plan_flying_writes_a_timed_path_within_its_duration(tmp_path, capsys):
    out = tmp_path / "flying.csv"
    code, text, err = _run(capsys, "plan", "--flying", 15, "--out", out)
    assert code == 0, err
    path = np.loadtxt(out, delimiter=",", skiprows=1)
    assert out.read_text().splitlines()[0] == "t_s,q1,q2,q3,q4,q5,q6"
    t = path[:, 0]
    assert t[0] == 0 and np.all(np.diff(t) > 0)
    found = re.search(r"flying path: (\d+) D-optimal waypoints, ([0-9.]+) s of robot time "
                      r"\(approach ([0-9.]+) s, readings along ([0-9.]+) s\)", text)
    assert found, text
    n, total, approach, flying = int(found[1]), *map(float, found.groups()[1:])
    assert path.shape == (n + 1, 7)  # the start pose and the waypoints
    assert total == pytest.approx(t[-1], abs=0.05)
    assert approach == pytest.approx(t[1], abs=0.05)
    assert flying <= 15.0 + 1e-6 and flying > 15.0 / 2
    speed = float(re.search(r"cable: up to (\d+) mm/s \(the sensor's limit 1000\)", text)[1])
    assert 0 < speed <= 1000


@pytest.mark.parametrize("args, words", [
    (("--flying", "0"), "must be > 0"),
    (("--flying", "-3"), "must be > 0"),
    (("--flying", "15", "--max-cable-speed", "20"), "the sensor's limit: 20"),
])
def test_a_bad_flying_value_is_one_line_and_exit_2(tmp_path, capsys, args, words):
    out = tmp_path / "flying.csv"
    code, _, err = _run(capsys, "plan", *args, "--out", out)
    said = [line for line in err.strip().splitlines() if not line.startswith("planning (")]
    assert code == 2 and words in err and len(said) == 1, err  # progress lines on a slow day
    assert not out.exists()
