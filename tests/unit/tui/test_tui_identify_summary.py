"""The identification screen's lines on the robust fit: outliers, blocks, drift, warnings
(`station.tui.screens.identify.robustness_lines`), from a real calibration's CAL.json."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from station.benchmarks.synthetic import HOOK_MM, measured_poses, true_values
from station.identify.calibrate import Settings, calibrate
from station.model.calibration import read_calibration
from station.model.parameters import ParameterLayout
from station.robots import load_robot
from station.tui.screens.identify import robustness_lines

SETTINGS = Settings(method="slm", model="joints", cv_folds=0, hook_mm=HOOK_MM)


@pytest.fixture(scope="module")
def session():
    """120 poses, rows 40-54 off by 0.5-3 mm (a slipped hook), every 11th row a visit of
    pose 0, the cable zero drifting by 0.4 mm."""
    rng = np.random.default_rng(7)
    layout = ParameterLayout.for_robot(load_robot("irb120"))
    data, _ = measured_poses(true_values(layout, rng), 120, rng, noise_mm=0.02)
    reference = np.zeros(120, bool)
    reference[::11] = True
    joints = data.joints_deg.copy()
    joints[reference] = joints[0]
    lengths = data.length_mm.copy()
    lengths[reference] = lengths[0] + rng.normal(0, 0.02, reference.sum())
    lengths[40:55] += np.linspace(0.5, 3.0, 15)
    lengths += 0.4 * np.arange(120) / 119
    return dataclasses.replace(data, joints_deg=joints, length_mm=lengths, cartesian_mm=None,
                               time_s=1.7e9 + 10.0 * np.arange(120), reference=reference)


def _lines(cal, tmp_path) -> list[str]:
    path = tmp_path / "CAL.json"
    path.write_text(json.dumps(cal.to_json()))
    return robustness_lines(read_calibration(path))


def test_the_summary_names_the_outliers_the_block_and_the_drift(session, tmp_path):
    cal = calibrate(session, SETTINGS)
    lines = _lines(cal, tmp_path)
    flagged = [i + 1 for i in cal.outliers]
    assert list(range(41, 56)) == [i for i in flagged if 41 <= i <= 55]
    assert lines[0].startswith(f"[yellow]{len(flagged)} outlier pose(s)[/yellow]")
    assert "weighted out by the robust fit: poses 41, 42" in lines[0]
    assert any("block(s) of consecutive outliers[/yellow]: poses 41-55" in line
               for line in lines)
    drift = [line for line in lines if "drift:" in line]
    assert len(drift) == 1 and "[yellow]drift:" in drift[0] and "removed" in drift[0]
    assert any("12% of the poses are outliers" in line for line in lines)  # the share warning
    assert not any("warning:[/yellow] 1 block(s)" in line for line in lines)  # shown once


def test_kept_outliers_and_an_unestimated_drift_are_said_so(session, tmp_path):
    plain = dataclasses.replace(session, reference=None)
    cal = calibrate(plain, dataclasses.replace(SETTINGS, exclude_outliers=False))
    lines = _lines(cal, tmp_path)
    assert "kept in the fit (--keep-outliers)" in lines[0]
    assert any("[dim]drift:[/dim]" in line and "could not be estimated" in line
               for line in lines)


def test_a_clean_fit_says_no_outliers(tmp_path):
    rng = np.random.default_rng(7)
    layout = ParameterLayout.for_robot(load_robot("irb120"))
    data, _ = measured_poses(true_values(layout, rng), 120, rng, noise_mm=0.02)
    lines = _lines(calibrate(data, SETTINGS), tmp_path)
    assert lines[0] == "no outlier poses (tukey loss)"
