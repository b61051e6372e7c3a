"""`station bench flying`'s table: each row's ratio to the same seed's 120-pose
stop-and-go error, the timing columns of flying rows only, the speed bands, refusals."""

from __future__ import annotations

import pytest

from station.benchmarks.flying import format_markdown
from station.cli import main


def _flying(seed: int, error: float, **fields) -> dict:
    return {"mode": "flying", "size": 60.0, "seed": seed, "robot_time_s": 60.7,
            "aligned_3d_mm": error, "offset_ms": 12.9, "offset_sigma_ms": 0.07,
            "true_offset_ms": 12.93, "lag_ms": 11.7, "true_lag_ms": 11.74,
            "readings_used": 11589, "readings_dropped": 2, "max_cable_speed_mm_s": 628.0,
            "identify_offset": True, "speed_fraction": None,
            "residual_by_speed": {"0-100": 0.023, "100-200": 0.036}} | fields


def test_the_table_gives_each_row_its_ratio_to_the_same_seeds_stop_and_go_run():
    rows = [{"mode": "stop-and-go", "size": 120, "seed": 4, "robot_time_s": 292.1,
             "aligned_3d_mm": 0.008},
            {"mode": "stop-and-go", "size": 30, "seed": 4, "robot_time_s": 80.0,
             "aligned_3d_mm": 0.02},
            _flying(4, 0.0092),
            _flying(4, 0.4, identify_offset=False, offset_sigma_ms=None),
            {"mode": "flying", "size": 60.0, "seed": 4, "identify_offset": True,
             "speed_fraction": 0.36, "refused": "the cable moves at up to 1073 mm/s"}]
    text = format_markdown({"seeds": [4], "cells": {"sim.toml": rows}})
    lines = text.splitlines()
    row = next(x for x in lines if "| flying 60 s |" in x)
    assert f"| {0.0092 / 0.008:.2f} |" in row and "12.900 (0.070) / 12.930" in row
    assert "11589 / 2" in row and "| 628 |" in row
    assert f"| {0.02 / 0.008:.2f} |" in next(x for x in lines if "stop-and-go 30" in x)
    held = next(x for x in lines if "offset held at 0 |" in x and "0.4000" in x)
    assert "(-)" in held
    assert any(x.startswith("| 4 | flying 60 s | 0.0230 | 0.0360 |") for x in lines)
    assert "Seed 4, flying 60 s, speed fraction 0.36: refused (the cable moves at up to " \
        "1073 mm/s)" in lines


@pytest.mark.parametrize("args, words", [
    (("--seeds", "a"), "--seeds"), (("--flights", "0"), "--flights"),
    (("--speed-fractions", "1.5"), "each in (0, 1]"), (("--configs", "nope.toml"), "nope.toml"),
])
def test_bench_flying_refuses_bad_options_in_one_line(tmp_path, capsys, args, words):
    code = main(["bench", "flying", *args, "--out-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert code == 2 and words in err and len(err.strip().splitlines()) == 1, err
