"""`station bench paper` and an rbf calibration end to end, in subprocesses."""

from __future__ import annotations

import json
import math

import pytest

from tests.cli import assert_clean_error, station

pytestmark = pytest.mark.system

ROW_KEYS = ["Before", "M1", "M2", "M3", "M4", "M5", "M6", "M7", "M8", "M9"]
LABELS = ["Before", "EKF", "BAS", "UKF", "PSO", "RBF", "LM", "DE", "SLM", "UKF+SLM"]
PAPER_RMSE_MM = {"lm": 0.50, "slm": 0.45, "ukf-slm": 0.43}


@pytest.fixture(scope="module")
def bench(tmp_path_factory, robotcali_csv):
    out = tmp_path_factory.mktemp("bench")
    result = station(
        "bench", "paper", "--data", robotcali_csv, "--cv", "2", "--out-dir", out, timeout=240
    )
    assert result.returncode == 0, result.stderr
    doc = json.loads((out / "bench-paper.json").read_text())
    return result, doc, (out / "bench-paper.md").read_text()


def test_every_method_has_its_row_in_both_tables(bench):
    result, doc, markdown = bench
    assert set(doc["tables"]) == {"joints", "cartesian"}
    assert doc["n_poses"] == 120 and doc["cv_folds"] == 2
    for model, rows in doc["tables"].items():
        assert [r["key"] for r in rows] == ROW_KEYS, model
        assert [r["label"] for r in rows] == LABELS
        for row in rows:
            for figure in (*row["metrics"].values(), row["cv"]["rmse_mm"], row["time_s"]):
                assert math.isfinite(figure) and figure >= 0, (model, row)
            assert row["metrics"]["rmse_mm"] <= row["metrics"]["max_mm"]
            assert row["paper"]["rmse_mm"] > 0
    for label in LABELS:
        assert f"| {label} |" in result.stdout
    assert markdown in result.stdout  # what is printed is what is written


def test_every_method_improves_on_before(bench):
    _, doc, _ = bench
    for model, rows in doc["tables"].items():
        before = rows[0]
        for row in rows[1:]:
            assert row["metrics"]["rmse_mm"] < before["metrics"]["rmse_mm"], (model, row["key"])
            assert row["cv"]["rmse_mm"] < before["cv"]["rmse_mm"], (model, row["key"])


@pytest.mark.parametrize("method", list(PAPER_RMSE_MM))
def test_beats_the_papers_own_figure_with_the_joints_model(bench, method):
    _, doc, _ = bench
    row = next(r for r in doc["tables"]["joints"] if r["method"] == method)
    assert row["paper"]["rmse_mm"] == PAPER_RMSE_MM[method]
    assert row["metrics"]["rmse_mm"] < PAPER_RMSE_MM[method]


def test_table_carries_the_papers_figures_and_the_before_note(bench):
    _, doc, markdown = bench
    rows = {r["key"]: r for r in doc["tables"]["joints"]}
    assert rows["Before"]["paper"] == {
        "rmse_mm": 2.09,
        "mean_abs_mm": 2.00,
        "max_mm": 3.36,
        "time_s": None,
    }
    assert rows["M8"]["paper"]["time_s"] == 50.59
    assert rows["M9"]["paper"]["max_mm"] == 1.05
    assert "anchor and cable zero" in markdown and "Std" in markdown
    assert "## `--model joints`" in markdown and "## `--model cartesian`" in markdown


def test_rbf_calibration_round_trips_and_evaluates(tmp_path, robotcali_csv):
    cal = tmp_path / "rbf.json"
    result = station("identify", robotcali_csv, "--method", "rbf", "--cv", "0", "--out", cal)
    assert result.returncode == 0, result.stderr
    doc = json.loads(cal.read_text())
    assert doc["method"] == "rbf" and doc["correction"]["kind"] == "rbf"
    assert len(doc["correction"]["joints_deg"]) == 120
    after = doc["metrics"]["after"]
    assert after["rmse_mm"] < doc["metrics"]["before"]["rmse_mm"]
    out = tmp_path / "eval.json"
    result = station("evaluate", cal, robotcali_csv, "--out", out)
    assert result.returncode == 0, result.stderr
    evaluation = json.loads(out.read_text())
    # Same poses: the correction read back from the file reproduces identify's figures.
    assert evaluation["metrics"]["calibrated"]["rmse_mm"] == pytest.approx(
        after["rmse_mm"], abs=1e-9
    )
    assert evaluation["metrics"]["nominal"]["rmse_mm"] == pytest.approx(
        doc["metrics"]["before"]["rmse_mm"], abs=1e-9
    )


def test_broken_rbf_correction_is_one_clear_line(tmp_path, robotcali_csv):
    cal = tmp_path / "rbf.json"
    made = station("identify", robotcali_csv, "--method", "rbf", "--cv", "0", "--out", cal)
    assert made.returncode == 0, made.stderr
    doc = json.loads(cal.read_text())
    doc["correction"]["correction_mm"] = doc["correction"]["correction_mm"][:5]
    cal.write_text(json.dumps(doc))
    result = station("evaluate", cal, robotcali_csv, "--out", tmp_path / "e.json")
    assert_clean_error(result, str(cal), "correction")


def test_bad_bench_arguments_are_one_clear_line(tmp_path, robotcali_csv):
    assert_clean_error(station("bench", "paper", "--models", "polar"), "--models")
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert_clean_error(
        station("bench", "paper", "--data", robotcali_csv, "--out-dir", blocker), "--out-dir"
    )
    assert_clean_error(station("bench", "paper", "--data", tmp_path / "none.csv"), "no such file")
    assert_clean_error(station("bench", "paper", "--data", robotcali_csv, "--cv", "1"), "--cv")
    assert_clean_error(station("bench", "speed", "--sizes", "ten"), "--sizes")
