"""`station identify` and `station evaluate` on the real RobotCali data (acceptance)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from tests.cli import assert_clean_error, station

pytestmark = pytest.mark.system

# Issue #2 acceptance, unregularised (--prior none): (after RMSE, cv RMSE) upper bounds in
# mm for ukf-slm. Issues #11 and #22, the default MAP fit (--prior tolerance, its scale
# chosen by the evidence, --terms auto): cv RMSE bounds, and no parameter beyond 5 sigmas
# of the chosen prior.
TARGETS = {"joints": (0.24, 0.30), "cartesian": (0.08, 0.12)}
MAP_CV_MM = {"joints": 0.33, "cartesian": 0.20}
PAPER_RMSE_MM = {"lm": 0.50, "slm": 0.45, "ukf-slm": 0.43}


@pytest.fixture(scope="module")
def calibrations(tmp_path_factory, robotcali_csv):
    """{model: (path, doc)} of the default (MAP) fit, and {(model, "none"): ...}."""
    out = tmp_path_factory.mktemp("identify")
    docs = {}
    for model in TARGETS:
        for prior in ("tolerance", "none"):
            path = out / f"cal-{model}-{prior}.json"
            extra = () if prior == "tolerance" else ("--prior", "none")
            result = station("identify", robotcali_csv, "--model", model, *extra, "--out", path)
            assert result.returncode == 0, result.stderr
            assert "RMSE" in result.stdout and f"prior: {prior}" in result.stdout
            docs[model if prior == "tolerance" else (model, prior)] = (
                path, json.loads(path.read_text()))
    return docs


@pytest.mark.parametrize("model", list(TARGETS))
def test_unregularised_ukf_slm_meets_accuracy_targets(calibrations, model):
    _, doc = calibrations[(model, "none")]
    after_max, cv_max = TARGETS[model]
    assert doc["method"] == "ukf-slm" and doc["model"] == model and doc["n_poses"] == 120
    assert doc["prior"]["kind"] == "none" and doc["settings"]["prior"] == "none"
    assert doc["metrics"]["after"]["rmse_mm"] <= after_max
    assert doc["metrics"]["cv"]["rmse_mm"] <= cv_max
    assert doc["metrics"]["before"]["rmse_mm"] > 2 * doc["metrics"]["after"]["rmse_mm"]


@pytest.mark.parametrize("model", list(TARGETS))
def test_map_fit_is_plausible_and_cross_validates(calibrations, model):
    _, doc = calibrations[model]
    assert doc["prior"]["kind"] == "tolerance" and doc["prior"]["length_sigma_mm"] > 0
    assert "estimated" in doc["prior"]["length_sigma_source"]
    assert doc["metrics"]["cv"]["rmse_mm"] <= MAP_CV_MM[model] < PAPER_RMSE_MM["ukf-slm"]
    assert doc["metrics"]["after"]["rmse_mm"] < doc["metrics"]["before"]["rmse_mm"]
    scale = doc["prior"]["scale"]
    assert set(scale["factors"]) >= {"lengths", "angles"}
    chosen = doc["final"]["candidates"][doc["final"]["chosen"]]  # the final stage's choice
    assert chosen["implausible"] == [] and chosen["factors"] == scale["factors"]
    assert chosen["region_out_max_ratio"] <= 1.2 and chosen["region_out_mean_ratio"] <= 0.8
    for p in doc["parameters"]:
        assert p["determined"] in ("data", "partly", "prior"), p
        assert abs(p["deviation"]) <= 5 * p["chosen_prior_sigma"], p
        if p["identified"]:
            assert p["posterior_sigma"] <= p["chosen_prior_sigma"] * (1 + 1e-9), p
    assert doc["terms"]["selection"]["requested"] == "auto"
    assert doc["adequacy"]["adequate"] is False  # a CSV: the sensor's noise is not known
    assert doc["adequacy"]["message"].startswith("sensor noise not known")
    held = {p["name"] for p in doc["parameters"] if not p["identified"]}
    assert held == {"theta1", "d1", "a6", "d6", "alpha6", "theta6"}  # the gauge convention


def test_calibration_json_has_the_documented_fields(calibrations):
    _, doc = calibrations["joints"]
    for key in (
        "method",
        "model",
        "n_poses",
        "metrics",
        "parameters",
        "anchor_mm",
        "outliers",
        "condition_number",
        "elapsed_s",
    ):
        assert key in doc
    for stage in ("before", "after", "cv"):
        assert set(doc["metrics"][stage]) == {"rmse_mm", "mean_abs_mm", "max_mm"}
    names = [p["name"] for p in doc["parameters"]]
    assert "beta2" in names[:31] and "anchor_x" in names[:31]
    assert names[31:] == doc["terms"]["parameters"]  # each family's parameters after the 31
    assert len(doc["values"]) == len(names)
    for key in ("chi2_per_dof", "sensor_sigma_mm", "residual_sigma_mm", "adequate", "message"):
        assert key in doc["adequacy"]
    for p in doc["parameters"]:
        assert p["unit"] in ("mm", "deg", "urad/Nm", "ppm")
        assert p["identified"] or p["reason"], p  # held at nominal only with a reason
    assert len(doc["anchor_mm"]) == 3


@pytest.mark.parametrize("method", list(PAPER_RMSE_MM))
def test_beats_the_papers_in_sample_rmse(tmp_path, robotcali_csv, method):
    out = tmp_path / "cal.json"
    result = station("identify", robotcali_csv, "--method", method, "--cv", "0", "--out", out)
    assert result.returncode == 0, result.stderr
    doc = json.loads(out.read_text())
    assert doc["metrics"]["cv"] is None
    assert doc["metrics"]["after"]["rmse_mm"] < PAPER_RMSE_MM[method]


def test_evaluate_applies_without_refitting(calibrations, tmp_path, robotcali_csv):
    path, doc = calibrations["cartesian"]
    out = tmp_path / "eval.json"
    result = station("evaluate", path, robotcali_csv, "--out", out)
    assert result.returncode == 0, result.stderr
    evaluation = json.loads(out.read_text())
    assert evaluation["n_poses"] == 120
    # Same poses, same parameters: evaluate reproduces identify's own figures.
    calibrated = evaluation["metrics"]["calibrated"]
    assert calibrated["rmse_mm"] == pytest.approx(doc["metrics"]["after"]["rmse_mm"], abs=1e-9)
    assert evaluation["metrics"]["nominal"]["rmse_mm"] == pytest.approx(
        doc["metrics"]["before"]["rmse_mm"], abs=1e-9
    )


def test_evaluate_flags_poses_just_inside_and_just_outside_the_envelope(
    calibrations, tmp_path, robotcali_csv
):
    path, doc = calibrations["cartesian"]
    envelope = doc["envelope"]
    assert envelope["n_poses"] == 120 and len(envelope["joints_deg"]) == 120
    lines = robotcali_csv.read_text().splitlines()
    header, rows = lines[0], [line.split(",") for line in lines[1:]]
    q4 = header.split(",").index("q4")
    top = max(rows, key=lambda row: float(row[q4]))  # the training pose furthest out in q4
    margin = envelope["margin_fraction"] * envelope["scale_deg"][3]
    probe = []
    for factor in (0.8, 1.2):  # just inside, just outside the widened q4 range
        row = list(top)
        row[q4] = f"{envelope['max_deg'][3] + factor * margin:.4f}"
        probe.append(",".join(row))
    data = _write(tmp_path / "probe.csv", "\n".join([header, *probe, *lines[1:4]]) + "\n")
    out = tmp_path / "eval.json"
    result = station("evaluate", path, data, "--out", out)
    assert result.returncode == 0, result.stderr
    evaluation = json.loads(out.read_text())
    inside = [p["inside_envelope"] for p in evaluation["poses"]]
    assert inside == [True, False, True, True, True]
    assert evaluation["outside_envelope"] == 1
    assert evaluation["metrics_by_envelope"]["outside"]["n_poses"] == 1
    warning = [line for line in result.stderr.splitlines() if "outside" in line]
    assert len(warning) == 1 and "1 of 5 poses lie outside" in warning[0], result.stderr
    assert "inside 4: calibrated RMSE" in warning[0]
    for pose in evaluation["poses"]:
        assert set(pose) >= {"nominal_mm", "calibrated_mm", "inside_envelope"}
    # all training poses are inside: no warning (an existing EVAL.json: --force replaces it)
    result = station("evaluate", path, robotcali_csv, "--out", out, "--force")
    assert result.returncode == 0 and "outside the calibration" not in result.stderr
    assert json.loads(out.read_text())["outside_envelope"] == 0


def _random_poses_csv(n: int) -> str:
    """n poses spread over the joint space: fewer than the parameters they excite."""
    rng = np.random.default_rng(5)
    q = rng.uniform([-90, -40, -60, -90, 30, -90], [90, 60, 40, 90, 100, 90], (n, 6))
    length = rng.uniform(400, 700, n)
    rows = "".join(
        ",".join(f"{v:.2f}" for v in (*row, L)) + "\n" for row, L in zip(q, length, strict=True)
    )
    return "q1,q2,q3,q4,q5,q6,L\n" + rows


def _write(path, text):
    path.write_text(text)
    return path


@pytest.mark.parametrize(
    "content, needle",
    [
        ("x,y,z,q1,q2,q3,q4,q5,q6\n1,2,3,4,5,6,7,8,9\n", "missing column"),
        ("q1,q2,q3,q4,q5,q6,L\n1,2,3,4,five,6,500\n", "not a number"),
        ("q1,q2,q3,q4,q5,q6,L\n1,2,3,4,5,6,nan\n", "not finite"),
        ("q1,q2,q3,q4,q5,q6,L\n1,2,3,4,5,6,-3\n", "positive"),
        (_random_poses_csv(15), "too few"),
        ("", "empty"),
    ],
)
def test_bad_input_is_one_clear_line(tmp_path, content, needle):
    data = _write(tmp_path / "bad.csv", content)
    assert_clean_error(station("identify", data, "--out", tmp_path / "c.json"), needle)


@pytest.mark.parametrize(
    "flags, needle",
    [
        (("--length-sigma", "-0.1"), "--length-sigma must be > 0"),
        (("--hook-sigma", "0"), "--hook-sigma must be > 0"),
    ],
)
def test_bad_prior_settings_are_one_clear_line(tmp_path, robotcali_csv, flags, needle):
    result = station("identify", robotcali_csv, *flags, "--out", tmp_path / "c.json")
    assert_clean_error(result, needle)
    assert not (tmp_path / "c.json").exists()


def test_unknown_method_and_missing_file(tmp_path, robotcali_csv):
    result = station("identify", robotcali_csv, "--method", "magic", "--out", tmp_path / "c.json")
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "magic" in result.stderr
    assert_clean_error(
        station("identify", tmp_path / "nope.csv", "--out", tmp_path / "c.json"), "no such file"
    )


def test_cartesian_model_needs_xyz(tmp_path):
    rows = "".join(f"{i},{i % 7},{-i % 5},1,{80 - i % 9},{i % 11},{500 + i}\n" for i in range(40))
    data = _write(tmp_path / "joints-only.csv", "q1,q2,q3,q4,q5,q6,L\n" + rows)
    assert_clean_error(
        station("identify", data, "--model", "cartesian", "--out", tmp_path / "c.json"), "x,y,z"
    )


def test_terms_prior_scale_and_a_sensor_figure_on_the_command_line(tmp_path, robotcali_csv):
    out = tmp_path / "cal.json"
    result = station("identify", robotcali_csv, "--model", "cartesian", "--terms", "none",
                     "--prior-scale", "fixed", "--sensor-sigma", "0.01", "--cv", "0",
                     "--out", out)
    assert result.returncode == 0, result.stderr
    doc = json.loads(out.read_text())
    assert doc["terms"]["families"] == [] and len(doc["parameters"]) == 31
    assert doc["prior"]["scale"]["chosen"].startswith("fixed")
    assert set(doc["final"]["candidates"]) <= {"fixed", "fixed + discrepancy"}
    chosen = doc["final"]["candidates"][doc["final"]["chosen"]]
    assert chosen["physical_rmse_mm"] == pytest.approx(0.2389, abs=5e-4)  # the physical fit
    assert doc["metrics"]["after"]["rmse_mm"] <= chosen["physical_rmse_mm"]  # + discrepancy
    adequacy = doc["adequacy"]
    assert adequacy["adequate"] is False and adequacy["chi2_per_dof"] > 20  # 0.24 mm residual
    assert "adequacy: the model does not explain the data" in result.stdout
    assert "terms: none (as asked)" in result.stdout
    bad = station("identify", robotcali_csv, "--terms", "gravity", "--out", tmp_path / "bad.json")
    assert_clean_error(bad, "unknown term family 'gravity'")
