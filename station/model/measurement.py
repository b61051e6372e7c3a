r"""Cable-length measurement models: predicted lengths and their Jacobian.

For pose i with joint angles q_i the hook position P_i is

    joints:     P_i = FK(q_i; theta)                                  (the paper's model)
    cartesian:  P_i = x_ctrl,i + FK(q_i; theta) - FK(q_i; theta_nom)

where x_ctrl,i is the flange position the controller reported (computed from its own
unrounded joint angles with its nominal model) and theta_nom the nominal kinematics
with the hook at the flange origin. The cartesian model uses x_ctrl as the zeroth-order
position, so rounding of the joint readout only enters through the small deviation term.
Both models predict

    L_i = |P_i - P0| + l0,     dL_i/dtheta = u_i^T dP_i/dtheta,  u_i = (P_i - P0)/|P_i - P0|,
    dL_i/dP0 = -u_i^T,         dL_i/dl0 = 1.
"""

from __future__ import annotations

import numpy as np

from station.errors import StationError
from station.model.choices import DEFAULT_MODEL, MODELS, ModelKind
from station.model.data import PoseData
from station.model.kinematics import Geometry, JointChain, directional_jacobian
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout


def default_model(data: PoseData) -> tuple[ModelKind, str]:
    """The default model for these poses and the note to show when it is not
    DEFAULT_MODEL ("" when it is)."""
    if data.cartesian_mm is not None:
        return DEFAULT_MODEL, ""
    return ModelKind.JOINTS, (f"model: joints ({data.source or 'the data'} has no controller "
                      "positions x,y,z, which the default cartesian model needs)")


class CableModel:
    """Predicts cable lengths for fixed poses as a function of the full parameter vector."""

    def __init__(self, layout: ParameterLayout, data: PoseData, kind: ModelKind):
        if kind not in MODELS:
            raise StationError(f"unknown model {kind!r} (choose {', '.join(MODELS)})")
        kind = ModelKind(kind)
        if kind is ModelKind.CARTESIAN and data.cartesian_mm is None:
            raise StationError(f"{data.source}: the cartesian model needs x,y,z columns")
        self.layout = layout
        self.kind = kind
        self.q_rad = np.radians(data.joints_deg)
        self._chain = JointChain(self.q_rad)
        self._link_rows = layout.link_jacobian_rows()
        if kind is ModelKind.CARTESIAN:
            nominal = self._chain.positions_mm(Geometry.nominal(layout.robot))
            self._base_mm = data.cartesian_mm - nominal
        else:
            self._base_mm = np.zeros_like(self.q_rad[:, :3])

    @property
    def n_poses(self) -> int:
        return int(self.q_rad.shape[0])

    @property
    def n_values(self) -> int:
        """Length of the parameter vector (the 31 of `station.parameters`; more with terms)."""
        return N_PARAMETERS

    def for_data(self, data: PoseData) -> CableModel:
        """The same model (kind, and any terms of a subclass) on other poses."""
        return CableModel(self.layout, data, self.kind)

    def hook_positions_mm(self, values: np.ndarray) -> np.ndarray:
        """P_i for every pose (N, 3)."""
        return self._base_mm + self._chain.positions_mm(self.layout.geometry(values))

    def predict(self, values: np.ndarray) -> np.ndarray:
        """Predicted cable lengths (N,) in mm."""
        p = self.hook_positions_mm(values)
        return np.linalg.norm(p - values[ANCHOR], axis=1) + values[CABLE_ZERO]

    def predict_batch(self, value_sets: np.ndarray, pose: int) -> np.ndarray:
        """Predicted length of one pose for M parameter vectors (M, 31) -> (M,)."""
        value_sets = np.atleast_2d(value_sets)
        chain = self._chain.pose(pose)
        p = self._base_mm[pose] + chain.positions_mm(self.layout.geometry(value_sets))[:, 0]
        return np.linalg.norm(p - value_sets[:, ANCHOR], axis=1) + value_sets[:, CABLE_ZERO]

    def predict_many(self, value_sets: np.ndarray, chunk_rows: int = 20000) -> np.ndarray:
        """Predicted lengths of every pose for M parameter vectors (M, 31) -> (M, N).

        Each parameter set broadcasts against the N poses; sets are taken in chunks of at
        most `chunk_rows` (set, pose) pairs to bound memory.
        """
        value_sets = np.atleast_2d(value_sets)
        out = np.empty((value_sets.shape[0], self.n_poses))
        step = max(1, chunk_rows // self.n_poses)
        for start in range(0, value_sets.shape[0], step):
            chunk = value_sets[start : start + step]
            p = self._base_mm + self._chain.positions_mm(self.layout.geometry(chunk))  # (m, N, 3)
            out[start : start + step] = (
                np.linalg.norm(p - chunk[:, None, ANCHOR], axis=-1) + chunk[:, None, CABLE_ZERO]
            )
        return out

    def predict_and_jacobian(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Predicted lengths (N,) and dL/dvalues (N, 31), analytic."""
        frames = self._chain.frames(self.layout.geometry(values))
        offset = self._base_mm.T + frames.position_mm - values[ANCHOR][:, None]  # (3, N)
        distance = np.sqrt(np.sum(offset**2, axis=0))
        u = offset / distance
        link_jac, hook_jac = directional_jacobian(frames, u)
        jac = np.empty((N_PARAMETERS, self.n_poses))
        jac[:24] = link_jac.reshape(30, self.n_poses)[self._link_rows]
        jac[HOOK] = hook_jac
        jac[ANCHOR] = -u
        jac[CABLE_ZERO] = 1.0
        return distance + values[CABLE_ZERO], jac.T
