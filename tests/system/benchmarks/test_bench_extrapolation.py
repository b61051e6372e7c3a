"""`station bench extrapolation`: narrow-pose calibrations checked on wide poses (issue 11)."""

from __future__ import annotations

import json

import pytest

from tests.cli import station

pytestmark = pytest.mark.system


@pytest.fixture(scope="module")
def bench(tmp_path_factory):
    out = tmp_path_factory.mktemp("extrapolation")
    result = station("bench", "extrapolation", "--seeds", "2", "--out-dir", out)
    assert result.returncode == 0, result.stderr
    return out, result, json.loads((out / "bench-extrapolation.json").read_text())


def test_the_prior_extrapolates_and_the_unregularised_fit_does_not(bench):
    out, result, doc = bench
    assert (out / "bench-extrapolation.md").read_text() in result.stdout
    rows = {(r["model"], r["prior"]): r for r in doc["rows"]}
    assert len(rows) == 4 and doc["n_check"] == 300
    for model in ("joints", "cartesian"):
        prior, none = rows[(model, "tolerance")]["wide"], rows[(model, "none")]["wide"]
        for figure in ("length_rmse_mm", "position_3d_rmse_mm"):
            ours = prior[figure]["calibrated"]
            assert ours < prior[figure]["nominal"], (model, figure, prior)
            assert ours <= none[figure]["calibrated"] / 3, (model, figure, ours, none)
        assert rows[(model, "tolerance")]["wide_outside_envelope"] == 300
        assert rows[(model, "tolerance")]["narrow_outside_envelope"] < 30


def test_evaluate_flags_the_wide_poses_as_outside_the_envelope(bench, tmp_path):
    out, _, _ = bench
    wide = out / "extrapolation-wide-poses.csv"
    cal = out / "extrapolation-cartesian-tolerance.json"
    result = station("evaluate", cal, wide, "--out", tmp_path / "e.json")
    assert result.returncode == 0, result.stderr
    evaluation = json.loads((tmp_path / "e.json").read_text())
    assert evaluation["outside_envelope"] == evaluation["n_poses"] == 300
    assert "300 of 300 poses lie outside the calibration's envelope" in result.stderr
