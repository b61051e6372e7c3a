"""The base parameter set: which parameters the poses can tell apart, decided numerically
(column-scaled Jacobian, QR with column pivoting, relative tolerance;
`station.identify.identifiability`); the term parameters are tested after the geometric
ones.
"""

from __future__ import annotations

import numpy as np

from station.identify.identifiability import base_parameters
from station.model.choices import ModelKind
from station.model.data import PoseData
from station.model.held import Held
from station.model.parameters import CABLE_ZERO, N_PARAMETERS, ParameterLayout
from station.model.terms.model import cable_model
from station.model.terms.termset import TermSet

NUISANCE = np.r_[np.arange(24, 27), CABLE_ZERO]  # anchor and cable zero: fitted "before"


def base_set(
    layout: ParameterLayout, data: PoseData, values: np.ndarray, keep: np.ndarray | None = None,
    terms: TermSet | None = None,
) -> tuple[np.ndarray, dict[int, Held], float]:
    """Base parameter set at `values` (always holding the anchor, cable zero and `keep`),
    decided on the joints model's Jacobian; term parameters after the geometric ones.

    The base set is a property of the kinematics and the poses. In the cartesian model the
    controller's rounded positions are slightly inconsistent with FK, which would make
    exact dependencies look merely ill-conditioned (condition numbers ~1e5, not ~1e1).
    """
    model = cable_model(layout, data, ModelKind.JOINTS, terms)
    jac = model.predict_and_jacobian(values)[1]
    names = [*layout.names, *([] if terms is None else terms.names)]
    forced = NUISANCE if keep is None else np.union1d(NUISANCE, keep)
    found = base_parameters(jac, names, np.arange(N_PARAMETERS), forced=forced)
    base, dropped = found.base, dict(found.dropped)
    if model.n_values > N_PARAMETERS:  # terms: tested after the geometric base set
        extra = base_parameters(jac, names, np.arange(N_PARAMETERS, model.n_values),
                                forced=base)
        base, dropped = extra.base, {**dropped, **extra.dropped}
        return base, dropped, extra.condition_number
    return base, dropped, found.condition_number
