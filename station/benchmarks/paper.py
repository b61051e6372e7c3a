"""The paper's Table II re-run: every method on the same poses, beside the paper's figures.

Li, Li & Luo, "A New Calibration Method for Industrial Robot Based on Step-Size
Levenberg-Marquardt Algorithm", Table II: RMSE, "Std" (which is the mean absolute error;
we call it mean abs) and Max of the cable-length error on the 120 RobotCali poses, for
Before and the methods M1..M9. Each of our rows is `station identify` with that method
(same front end: base set, outlier screen, seeded k-fold CV): in-sample RMSE / mean abs
/ max, the cross-validated RMSE, and the identification time (without the CV refits).

Our "Before" is the nominal kinematics with the cable anchor and cable zero fitted
(without them there is no model at all); the paper's Before fits neither, so ours is
lower. Its CV refits the anchor and zero on each training fold.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from station.benchmarks.reports import number
from station.errors import StationError
from station.identify.calibrate import Settings, calibrate, fit_before
from station.identify.metrics import length_metrics
from station.identify.prior import GeometrySigma
from station.identify.robust import rule_text
from station.model.data import PoseData
from station.model.measurement import CableModel, ModelKind
from station.model.parameters import ParameterLayout
from station.robots import load_robot

# (key, paper label, our method or None for Before)
ROWS: tuple[tuple[str, str, str | None], ...] = (
    ("Before", "Before", None),
    ("M1", "EKF", "ekf"),
    ("M2", "BAS", "bas"),
    ("M3", "UKF", "ukf"),
    ("M4", "PSO", "pso"),
    ("M5", "RBF", "rbf"),
    ("M6", "LM", "lm"),
    ("M7", "DE", "de"),
    ("M8", "SLM", "slm"),
    ("M9", "UKF+SLM", "ukf-slm"),
)
# Table II: RMSE, "Std" (= mean absolute error), Max, mm.
PAPER_TABLE_II: dict[str, tuple[float, float, float]] = {
    "Before": (2.09, 2.00, 3.36),
    "M1": (0.66, 0.56, 1.71),
    "M2": (0.70, 0.56, 1.76),
    "M3": (0.64, 0.55, 1.51),
    "M4": (0.59, 0.49, 1.28),
    "M5": (0.85, 0.72, 1.91),
    "M6": (0.50, 0.41, 1.16),
    "M7": (0.67, 0.58, 1.59),
    "M8": (0.45, 0.36, 1.13),
    "M9": (0.43, 0.35, 1.05),
}
PAPER_TIME_S = {"M8": 50.59}  # the only time the paper gives: SLM's convergence
NOTES = (
    "Our Before fits the cable anchor and cable zero to the nominal kinematics; the "
    "paper's Before fits neither, so our Before is much lower than the paper's.",
    'mean abs is the mean absolute error, which the paper labels "Std".',
    "In-sample figures are on the poses the method was fitted to; CV RMSE is pooled "
    "held-out error of seeded k-fold cross-validation (the honest figure, notably for "
    "RBF, which can fit the in-sample poses almost exactly).",
    "time is identification wall time on this machine (nominal fit, base set, estimator, "
    "outlier screen), without the CV refits; the paper gives only SLM's (50.59 s).",
    "The paper's figures are for its joint-angle model; they stand beside the cartesian "
    "table for reference only.",
)

# The paper's method is unregularised least squares (--prior none). The anchor, hook and
# cable zero sigmas only set the Kalman filters' initial covariance and the population
# methods' search scale here: a tape measurement, as the comparators were tuned with.
PAPER_GEOMETRY_SIGMA = GeometrySigma(anchor_mm=5.0, hook_mm=5.0, cable_zero_mm=5.0)


def _paper(key: str) -> dict[str, float | None]:
    rmse, mean_abs, max_mm = PAPER_TABLE_II[key]
    return {
        "rmse_mm": rmse,
        "mean_abs_mm": mean_abs,
        "max_mm": max_mm,
        "time_s": PAPER_TIME_S.get(key),
    }


def before_row(data: PoseData, settings: Settings) -> dict[str, Any]:
    """Before: nominal kinematics, anchor and cable zero fitted; with CV on the same folds."""
    layout = ParameterLayout.for_robot(load_robot(settings.robot))
    hook = np.array(settings.hook_mm, float)
    start = time.perf_counter()
    model = CableModel(layout, data, settings.model)
    values = fit_before(model, data.length_mm, hook)
    elapsed = time.perf_counter() - start
    metrics = length_metrics(model.predict(values) - data.length_mm)
    cv = None
    if settings.cv_folds:
        order = np.random.default_rng(settings.seed).permutation(data.n_poses)
        held_out = np.empty(data.n_poses)
        for fold in np.array_split(order, settings.cv_folds):
            train = data.subset(np.setdiff1d(order, fold))
            fold_values = fit_before(
                CableModel(layout, train, settings.model), train.length_mm, hook
            )
            test = data.subset(fold)
            held_out[fold] = (
                CableModel(layout, test, settings.model).predict(fold_values) - test.length_mm
            )
        cv = length_metrics(held_out)
    return {
        "metrics": metrics,
        "cv": cv,
        "time_s": elapsed,
        "outliers": 0,
        "status": "converged",
        "message": "nominal kinematics, anchor and cable zero fitted",
    }


def method_row(data: PoseData, settings: Settings) -> dict[str, Any]:
    """One method through the identification front end (`calibrate`)."""
    calibration = calibrate(data, settings)
    return {
        "metrics": calibration.metrics["after"],
        "cv": calibration.metrics["cv"],
        "time_s": calibration.elapsed_s,
        "outliers": len(calibration.outliers),
        "status": calibration.status,
        "message": calibration.message,
    }


def run_paper(
    data: PoseData,
    models: tuple[ModelKind, ...] = ("joints", "cartesian"),
    cv_folds: int = 10,
    seed: int = 0,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """{data, n_poses, cv_folds, seed, notes, tables: {model: [row, ...]}}."""
    if cv_folds and not 2 <= cv_folds <= data.n_poses:
        raise StationError(f"--cv must be 0 or between 2 and the number of poses ({data.n_poses})")
    tables: dict[str, list[dict[str, Any]]] = {}
    for model in models:
        rows = []
        for key, label, method in ROWS:
            if log:
                log(f"{model}: {key} {label} ...")
            settings = Settings(method=method or "lm", model=model, cv_folds=cv_folds, seed=seed,
                                prior="none", loss="linear", terms=(),
                                geometry_sigma=PAPER_GEOMETRY_SIGMA)  # the paper's model
            row = before_row(data, settings) if method is None else method_row(data, settings)
            rows.append({"key": key, "label": label, "method": method, **row, "paper": _paper(key)})
        tables[model] = rows
    return {
        "data": data.source,
        "n_poses": data.n_poses,
        "cv_folds": cv_folds,
        "seed": seed,
        "notes": list(NOTES),
        "tables": tables,
    }


def format_table(rows: list[dict[str, Any]]) -> str:
    """One model's table as Markdown (ours beside the paper's)."""
    lines = [
        "| # | method | RMSE mm | mean abs mm | max mm | CV RMSE mm | time s "
        '| paper RMSE | paper mean abs ("Std") | paper max | paper time s |',
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        m, cv, paper = row["metrics"], row["cv"], row["paper"]
        ours_mm = (m["rmse_mm"], m["mean_abs_mm"], m["max_mm"],
                   None if cv is None else cv["rmse_mm"])
        time_and_paper = (row["time_s"], paper["rmse_mm"], paper["mean_abs_mm"],
                          paper["max_mm"], paper["time_s"])
        cells = [*(number(v, 3, "") for v in ours_mm),
                 *(number(v, 2, "") for v in time_and_paper)]
        key = "" if row["method"] is None else row["key"]
        lines.append(f"| {key} | {row['label']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def format_markdown(doc: dict[str, Any]) -> str:
    """The whole report: one table per model, then the notes."""
    source = Path(doc["data"]).name if doc["data"] else "data"
    cv = f"{doc['cv_folds']}-fold CV" if doc["cv_folds"] else "no CV"
    parts = [
        f"# Paper Table II re-run ({source}, {doc['n_poses']} poses, {cv}, seed {doc['seed']})",
        "",
    ]
    for model, rows in doc["tables"].items():
        title = "joint-angle model (the paper's)" if model == "joints" else f"{model} model"
        parts += [f"## `--model {model}`: {title}", "", format_table(rows), ""]
        outliers = [f"{r['key']} {r['outliers']}" for r in rows if r["outliers"]]
        if outliers:
            parts += [f"Outlier poses excluded ({rule_text('linear')}): "
                      f"{', '.join(outliers)}.", ""]
    parts += ["Notes:", ""] + [f"- {note}" for note in doc["notes"]]
    return "\n".join(parts) + "\n"
