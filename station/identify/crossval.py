"""Step 5: k-fold cross-validation (seeded): fit steps 1-3 on k-1 folds with the full
data's free parameters, predict the held-out fold with the training fold's parameters,
anchor and cable zero; the pooled held-out residuals give the `cv` figures.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from station.identify.fit import Fit, fit_poses
from station.identify.settings import Settings
from station.model.data import PoseData
from station.model.parameters import ParameterLayout
from station.model.terms.model import cable_model

# calibrate's `progress(text, fraction)`: what it does now and how far it is (0..1); the
# fit and the screening take the first FIT_SHARE, the cross-validation folds the rest.
Progress = Callable[[str, float], None]


FIT_SHARE = 0.3


def cross_validate(
    data: PoseData, settings: Settings, layout: ParameterLayout, free: np.ndarray,
    full: Fit | None = None, progress: Progress | None = None,
) -> np.ndarray:
    """Held-out residual of every pose from `settings.cv_folds`-fold CV (seeded shuffle).

    A fold's answer is its own fit's. With the tolerance prior and a method whose answer
    is the minimum its last stage converges to (`Method.warm_cv_stage`), that minimum does
    not depend on where the search starts (the MAP cost is well-posed), so each fold starts its last
    stage, its anchor fit and its sigma_L from `full` (the fit of all the data) instead of
    repeating the first stage (the UKF's pass over the poses) from the prior: the same
    folds' minima in a fraction of the time (the unit tests compare both ways)."""
    folds = settings.cv_folds
    order = np.random.default_rng(settings.seed).permutation(data.n_poses)
    held_out = np.empty(data.n_poses)
    warm = full if (full is not None and settings.has_prior
                    and settings.method.warm_cv_stage is not None) else None
    terms = None if full is None else full.terms
    for k, fold in enumerate(np.array_split(order, folds)):
        if progress is not None:
            progress(f"cross-validation: fold {k + 1} of {folds}",
                     FIT_SHARE + (1 - FIT_SHARE) * k / folds)
        train = np.setdiff1d(order, fold)
        fit = fit_poses(data.subset(train), settings, layout, free, warm, terms)
        test = data.subset(fold)
        predicted = fit.predict_mm(cable_model(layout, test, settings.model, terms), test)
        held_out[fold] = predicted - test.length_mm
    return held_out
