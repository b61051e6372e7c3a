"""Step 0's joint fit: the cable zero's drift over the collection, its shape fitted
jointly with the kinematics on every kept pose.

L_i = f(q_i; theta) + d(t_i), d(t_first) = 0, the constant staying in the cable zero;
the shape (polynomial or warm-up, `station.identify.drift`) is chosen by BIC,
N log(RSS / N) + p log N, over the kept poses.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from station.identify import drift as drift_fit
from station.identify.drift import DriftFit
from station.identify.fit import Fit, condition_number, map_estimate
from station.identify.methods import get_estimator
from station.identify.problem import OffsetProblem, Repeats
from station.identify.result import Result
from station.identify.settings import Settings
from station.model.data import PoseData

DRIFT_PRIOR_SIGMA_MM = 100.0  # MAP prior of the drift's shape coefficients: flat in effect
WARM_UP_SEARCH = 3.0  # the joint fit searches a warm-up's T within this factor of the visits'
WARM_UP_XATOL = 0.005  # on log T


def joint_drift_fit(fit: Fit, measured: PoseData, drift: DriftFit, settings: Settings
                     ) -> tuple[Fit, DriftFit]:
    """Step 0's joint fit (`_joint_shape_fit`) of the visits' shape and, if they had one,
    of the best shape of the other family (polynomial or warm-up): the one with the
    smaller BIC over every kept pose, N log(RSS / N) + p log N (p the shape's parameters,
    a warm-up's T among them; RSS of the whitened cable residuals). The visits alone pick
    a cubic for a warm-up in about a quarter of the collections (virtual cell, creep
    0.3 mm, 11-12 visits), and a cubic misses a warm-up by microns at the start."""
    fits = [_joint_shape_fit(fit, measured, shape, settings)
            for shape in (drift, drift.rival) if shape is not None]
    joint, found, _ = min(fits, key=lambda f: f[2])
    return joint, found


def _joint_shape_fit(fit: Fit, measured: PoseData, drift: DriftFit, settings: Settings
                     ) -> tuple[Fit, DriftFit, float]:
    """Step 0's joint fit of one shape, and its BIC (`joint_drift_fit`): the kinematics
    and the drift's shape together, from `fit` (on the poses corrected by the visits'
    drift) and the visits' coefficients of that shape, on the `measured`
    (uncorrected) kept poses: L_i = f(q_i; theta) + d(t_i), d(t_first) = 0, the
    constant staying in the cable zero. The problem is `fit`'s with the drift's columns
    and the visits whitened as repeats of one pose (`OffsetProblem`, `Repeats`: their
    noise the drift fit's, every pose's scatter sigma_L); it is solved by the converging
    stage (SLM, or LM for `lm`) with sigma_L re-estimated as in step 3. A warm-up's time
    constant T, on which the
    columns depend, is the one minimising that problem's cost (at the fit's sigma_L),
    searched (bounded Brent on log T) within a factor WARM_UP_SEARCH of the visits'."""
    clock = drift_fit.clock_of(measured, drift)
    method = settings.method.gauss_newton_stage
    x0 = np.r_[fit.result.x, drift.coefficients[1:]]
    sigma_l = (fit.problem.length_sigma_mm if fit.problem.has_prior else
               float(np.sqrt(np.mean(fit.problem.residuals(fit.result.x) ** 2))))
    visits = np.flatnonzero(measured.reference) if measured.reference is not None else []
    repeats = (Repeats(np.asarray(visits), float(drift.noise_mm), float(sigma_l))
               if len(visits) > 1 and drift.noise_mm else None)

    def solve(shape: DriftFit, estimate_sigma: bool) -> tuple[OffsetProblem, Result]:
        problem = OffsetProblem(fit.problem, shape.columns(clock), DRIFT_PRIOR_SIGMA_MM,
                                measured.length_mm, repeats)
        if problem.has_prior:
            return map_estimate(problem, method, settings.seed, estimate_sigma, x0)[:2]  # type: ignore
        return problem, get_estimator(method)(problem, x0, seed=settings.seed)

    if drift.time_constant is not None:
        import scipy.optimize  # imported with scipy.stats by the drift's F test already

        def cost(log_t: float) -> float:
            problem, result = solve(replace(drift, time_constant=float(np.exp(log_t))), False)
            f = problem.objective(result.x)
            return float(f @ f)

        around = np.log(drift.time_constant)
        low = max(around - np.log(WARM_UP_SEARCH), np.log(drift_fit.WARM_UP_TAU[0]))
        high = min(around + np.log(WARM_UP_SEARCH), np.log(drift_fit.WARM_UP_TAU[-1]))
        best = scipy.optimize.minimize_scalar(cost, bounds=(low, high), method="bounded",
                                              options={"xatol": WARM_UP_XATOL})
        drift = replace(drift, time_constant=float(np.exp(best.x)))
    problem, result = solve(drift, settings.length_sigma_mm is None)
    condition = (condition_number(problem.objective_and_jacobian(result.x)[1])
                 if problem.has_prior else fit.condition_number)
    result.message = (f"{fit.result.message}; then the drift's shape jointly with the "
                      f"kinematics by {method}: {result.message}")
    result.elapsed_s += fit.result.elapsed_s
    result.history = fit.result.history + result.history
    joint = Fit(fit.model, fit.base_values, problem, result, fit.held, condition,
                fit.length_sigma_source, fit.terms, fit.scale)
    r = problem.residuals(result.x)
    n_shape = problem.columns.shape[1] + (drift.time_constant is not None)
    bic = r.size * np.log(max(float(r @ r), 1e-18) / r.size) + n_shape * np.log(r.size)
    return joint, drift_fit.with_shape(drift, problem.offsets(result.x)), float(bic)
