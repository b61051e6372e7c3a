"""Speed benchmark: our estimators beside least_squares with finite-difference Jacobians.

Each case builds the identification problem exactly as `station identify` does (nominal
fit of anchor and cable zero; with `--prior none` the numerical base set, with the
default `--prior tolerance` the MAP problem on all but the gauge-fixed parameters at its
converged cable-length sigma) and times, in the same process and run, (a) our estimator
and (b) scipy.optimize.least_squares(method="lm", jac="2-point", x_scale="jac") with the
tolerances of our `lm` on the same objective and start. One more case times what
`identify` runs with the prior: the estimator and the sigma_L rounds
(`calibrate.map_estimate`). Timings are wall-clock medians over a few repeats (fewer
when a run is slow; ours three times as many, as they are cheap); the final RMSE of both
shows they reach the same minimum (for the unregularised ukf-slm on RobotCali within a
micrometre: SLM stops once the RMSE stalls in that flat valley). Cases: `ukf-slm` on
the 120 RobotCali poses (both priors, and with the sigma_L rounds), `lm` on 1,000 and
10,000 synthetic poses from known true parameters (no prior).
"""

from __future__ import annotations

import statistics
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import scipy.optimize

from station.benchmarks.measure import run_times
from station.benchmarks.synthetic import synthetic_poses
from station.identify import get_estimator
from station.identify.calibrate import (
    NUISANCE,
    Settings,
    fit_before,
    identification_problem,
    prior_sigma,
)
from station.identify.fit import LENGTH_SIGMA_START_MM, map_estimate
from station.identify.identifiability import base_parameters
from station.identify.problem import Problem
from station.model.data import PoseData
from station.model.measurement import CableModel, ModelKind
from station.model.parameters import N_PARAMETERS, ParameterLayout
from station.robots import load_robot
from station.session.pose_files import load_poses

SYNTHETIC_SIZES = (1000, 10000)
REPEATS = 5
OURS_FACTOR = 3
BUDGET_S = 20.0  # stop repeating a timing once it has used this much


def build_problem(data: PoseData, model: ModelKind = "joints", robot: str = "irb120",
                  prior: str = "none") -> Problem:
    """The Problem `station identify` would hand its estimator (steps 1-2 of calibrate);
    with the prior at the cable-length sigma its fixed point converged to."""
    layout = ParameterLayout.for_robot(load_robot(robot))
    if prior == "tolerance":
        return identification_problem(data, Settings(model=model, robot=robot, cv_folds=0))
    cable = CableModel(layout, data, model)
    base_values = fit_before(cable, data.length_mm, np.zeros(3))
    jac = cable.predict_and_jacobian(base_values)[1]
    found = base_parameters(jac, list(layout.names), np.arange(N_PARAMETERS), forced=NUISANCE)
    return Problem(cable, data.length_mm, found.base, base_values, prior_sigma(layout))


def finite_difference_lm(problem: Problem) -> scipy.optimize.OptimizeResult:
    """least_squares as our `lm` runs it, but with 2-point finite-difference Jacobians.

    `n_residual_calls` on the answer counts every residual evaluation, the finite
    differences included (scipy's own nfev leaves those out for method="lm").
    """
    calls = 0

    def residuals(x: np.ndarray) -> np.ndarray:
        nonlocal calls
        calls += 1
        return problem.objective(x)

    solution = scipy.optimize.least_squares(
        residuals, problem.x0, jac="2-point", method="lm", x_scale="jac", xtol=1e-12, ftol=1e-12
    )
    solution.n_residual_calls = calls
    return solution


def _rmse(r: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.asarray(r) ** 2)))


def time_case(name: str, method: str, problem: Problem, repeats: int = REPEATS,
              with_sigma_rounds: bool = False) -> dict[str, Any]:
    """Time `method` and the finite-difference reference on one problem (ours with the
    sigma_L rounds from the starting sigma when `with_sigma_rounds`)."""
    estimator = get_estimator(method)

    def ours_run():
        if with_sigma_rounds:
            start = problem.with_length_sigma(LENGTH_SIGMA_START_MM)
            return map_estimate(start, method)[1]
        return estimator(problem, problem.x0)

    # Ours is cheap: three times the runs, so one busy moment of the machine moves the
    # median less.
    ours_times, ours = run_times(ours_run, OURS_FACTOR * repeats, BUDGET_S)
    ref_times, ref = run_times(lambda: finite_difference_lm(problem), repeats, BUDGET_S)
    ours_s, ref_s = statistics.median(ours_times), statistics.median(ref_times)
    return {
        "case": name,
        "method": method,
        "prior": "tolerance" if problem.has_prior else "none",
        "sigma_rounds": with_sigma_rounds,
        "n_poses": problem.n_poses,
        "n_parameters": problem.n_free,
        "ours_s": ours_s,
        "ours_min_s": min(ours_times),
        "ours_runs": len(ours_times),
        "ours_rmse_mm": ours.rmse_mm,
        "ours_iterations": ours.n_iterations,
        "reference": 'least_squares(method="lm", jac="2-point")',
        "reference_s": ref_s,
        "reference_runs": len(ref_times),
        "reference_rmse_mm": _rmse(problem.residuals_of(ref.fun)),
        "reference_residual_calls": int(ref.n_residual_calls),
        "speedup": ref_s / ours_s if ours_s > 0 else float("nan"),
    }


def run_speed(
    fixture: str | Path,
    sizes: tuple[int, ...] = SYNTHETIC_SIZES,
    seed: int = 0,
    repeats: int = REPEATS,
    log: Callable[[str], None] | None = None,
) -> dict[str, Any]:
    """All speed cases: ukf-slm on the fixture, lm on each synthetic size."""
    cases = []
    data = load_poses(fixture)
    if log:
        log(f"timing ukf-slm on {data.n_poses} poses of {fixture} ...")
    name = Path(fixture).name
    cases.append(time_case(name, "ukf-slm", build_problem(data), repeats))
    with_prior = build_problem(data, prior="tolerance")
    cases.append(time_case(name, "ukf-slm", with_prior, repeats))
    cases.append(time_case(f"{name}, sigma_L rounds", "ukf-slm", with_prior, repeats,
                           with_sigma_rounds=True))
    for n in sizes:
        synthetic, _ = synthetic_poses(n, seed=seed)
        if log:
            log(f"timing lm on {n} synthetic poses ...")
        cases.append(time_case(f"synthetic {n}", "lm", build_problem(synthetic), repeats))
    return {"seed": seed, "repeats": repeats, "cases": cases}


def format_speed(doc: dict[str, Any]) -> str:
    """Markdown table of the speed cases."""
    lines = [
        "| case | method | prior | poses | params | ours s | ours RMSE mm "
        "| least_squares 2-point s | its RMSE mm | its residual calls | speed-up |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for c in doc["cases"]:
        lines.append(
            f"| {c['case']} | {c['method']} | {c['prior']} | {c['n_poses']} | {c['n_parameters']} "
            f"| {c['ours_s']:.3f} (n={c['ours_runs']}, min {c['ours_min_s']:.3f}) "
            f"| {c['ours_rmse_mm']:.4f} "
            f"| {c['reference_s']:.3f} (n={c['reference_runs']}) | {c['reference_rmse_mm']:.4f} "
            f"| {c['reference_residual_calls']} | {c['speedup']:.1f}x |"
        )
    lines.append("")
    lines.append(
        "Wall-clock medians (and our minimum) of n runs in one process; "
        "speed-up = least_squares median / ours. "
        'The reference is scipy.optimize.least_squares(method="lm", jac="2-point", '
        'x_scale="jac", xtol=ftol=1e-12) on the same residuals and start.'
    )
    return "\n".join(lines)
