"""`station bench speed` in a subprocess, at a small size (timings are not asserted)."""

from __future__ import annotations

import json

import pytest

from tests.cli import station

pytestmark = pytest.mark.system


def test_speed_runs_each_case_beside_finite_differences(tmp_path, robotcali_csv):
    result = station(
        "bench",
        "speed",
        "--data",
        robotcali_csv,
        "--sizes",
        "200",
        "--repeats",
        "1",
        "--out-dir",
        tmp_path,
        timeout=240,
    )
    assert result.returncode == 0, result.stderr
    doc = json.loads((tmp_path / "bench-speed.json").read_text())
    cases = {c["method"] + ":" + str(c["n_poses"]): c for c in doc["cases"]
             if c["prior"] == "none"}
    assert set(cases) == {"ukf-slm:120", "lm:200"}
    with_prior = [c for c in doc["cases"] if c["prior"] == "tolerance"]
    assert [c["sigma_rounds"] for c in with_prior] == [False, True]
    for case in with_prior:  # the MAP problem: the same minimum with either Jacobian
        assert case["method"] == "ukf-slm" and case["n_parameters"] == 25
        assert case["ours_rmse_mm"] == pytest.approx(case["reference_rmse_mm"], rel=1e-2)
    for case in cases.values():
        assert case["ours_s"] > 0 and case["reference_s"] > 0 and case["speedup"] > 0
        assert case["reference_residual_calls"] > case["n_parameters"]
    # Same problem, same minimum: MINPACK with analytic and with finite-difference Jacobians.
    lm = cases["lm:200"]
    assert lm["ours_rmse_mm"] == pytest.approx(lm["reference_rmse_mm"], rel=1e-3)
    # SLM stops once the RMSE stalls (< 0.1 % over 10 steps) in RobotCali's flat valley,
    # within a micrometre of where the reference, run to 1e-12, ends.
    ukf_slm = cases["ukf-slm:120"]
    assert ukf_slm["ours_rmse_mm"] == pytest.approx(ukf_slm["reference_rmse_mm"], rel=5e-3)
    # Synthetic poses from known parameters: the fit reaches the noise, not the nominal error.
    assert cases["lm:200"]["ours_rmse_mm"] < 0.05
    assert "| ukf-slm |" in result.stdout and "| lm |" in result.stdout
