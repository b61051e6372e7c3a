r"""The cable model with term families: `TermModel`, a `CableModel` over 31 + T parameters.

With the term vector t (after the 31 geometric entries) the model is

    P_i = base_i + FK(q_i + B_i t; theta),     d_i = |P_i - P0|,   u_i = (P_i - P0) / d_i,
    L_i = (1 + s) d_i - u_i^T S u_i + l0

(`families`: B the joint families' basis, s the sensor scale, S the exit point's matrix;
base_i is 0 for the joints model, x_ctrl,i - FK(q_i; theta_nom) for the cartesian one,
from the unperturbed joint angles). Its Jacobian follows the geometric one with the
cable direction u replaced by the gradient of L with respect to P,

    w = dL/dP = (1 + s) u - (I - u u^T) (2 S u) / d,

which `kinematics.directional_jacobian` takes as its direction (it is linear in it); a
joint offset enters exactly as that joint's theta does, so dL/dt_joint = J_theta B;
dL/ds = d and dL/dS_k = -u^T M_k u.
"""

from __future__ import annotations

import numpy as np

from station.model.choices import FamilyName
from station.model.data import PoseData
from station.model.kinematics import JointChain, directional_jacobian
from station.model.measurement import CableModel, ModelKind
from station.model.parameters import ANCHOR, CABLE_ZERO, HOOK, N_PARAMETERS, ParameterLayout
from station.model.terms import families as fam
from station.model.terms.termset import TermSet


class TermModel(CableModel):
    """`CableModel` with the term families of `terms` (module docstring)."""

    def __init__(self, layout: ParameterLayout, data: PoseData, kind: ModelKind,
                 terms: TermSet) -> None:
        super().__init__(layout, data, kind)
        self.terms = terms
        self.data = data
        self.basis = terms.joint_basis(data, layout.robot)  # (N, 6, T)
        self._scale = (N_PARAMETERS + terms.slice_of(FamilyName.SCALE).start
                       if FamilyName.SCALE in terms.families else None)
        self._exit = None
        if FamilyName.EXIT in terms.families:
            inner = terms.slice_of(FamilyName.EXIT)
            self._exit = slice(N_PARAMETERS + inner.start, N_PARAMETERS + inner.stop)
        self._theta_rows = 3 * 6 + np.arange(6)  # theta's row block in the link Jacobian

    @property
    def n_values(self) -> int:
        return N_PARAMETERS + self.terms.n_parameters

    def for_data(self, data: PoseData) -> TermModel:
        return TermModel(self.layout, data, self.kind, self.terms)  # type: ignore[arg-type]

    # -- pieces ---------------------------------------------------------------------------
    def joint_offsets_rad(self, values: np.ndarray) -> np.ndarray:
        """B t (N, 6): link minus reported joint angles."""
        return self.basis @ np.asarray(values, float)[N_PARAMETERS:]

    def _chain_for(self, values: np.ndarray) -> JointChain:
        if not self.terms.has_joint_terms:
            return self._chain
        offsets = self.joint_offsets_rad(values)
        return self._chain if not np.any(offsets) else JointChain(self.q_rad + offsets)

    def _sensor(self, values: np.ndarray) -> tuple[float, np.ndarray]:
        scale = 0.0 if self._scale is None else float(values[self._scale])
        exit_s = np.zeros((3, 3)) if self._exit is None else fam.exit_matrix(values[self._exit])
        return scale, exit_s

    # -- the CableModel interface -----------------------------------------------------------
    def hook_positions_mm(self, values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, float)
        return self._base_mm + self._chain_for(values).positions_mm(self.layout.geometry(values))

    def _length(self, p: np.ndarray, values: np.ndarray) -> np.ndarray:
        offset = p - values[ANCHOR]
        d = np.linalg.norm(offset, axis=-1)
        scale, exit_s = self._sensor(values)
        u = offset / d[..., None]
        return (1.0 + scale) * d - np.einsum("...k,kl,...l->...", u, exit_s, u) \
            + values[CABLE_ZERO]

    def predict(self, values: np.ndarray) -> np.ndarray:
        values = np.asarray(values, float)
        return self._length(self.hook_positions_mm(values), values)

    def predict_many(self, value_sets: np.ndarray, chunk_rows: int = 20000) -> np.ndarray:
        value_sets = np.atleast_2d(value_sets)
        return np.array([self.predict(v) for v in value_sets])

    def predict_batch(self, value_sets: np.ndarray, pose: int) -> np.ndarray:
        """One pose for M parameter vectors (M, 31 + T) -> (M,): set m at the link angles
        its own terms give (one chain of M 'poses', the m-th with the m-th geometry)."""
        value_sets = np.atleast_2d(np.asarray(value_sets, float))
        geometry = self.layout.geometry(value_sets)
        q = self.q_rad[pose] + value_sets[:, N_PARAMETERS:] @ self.basis[pose].T  # (M, 6)
        positions = JointChain(q).positions_mm(geometry)  # (M sets, M poses, 3)
        m = np.arange(value_sets.shape[0])
        p = self._base_mm[pose] + positions[m, m]
        return np.array([self._length(p[k], value_sets[k]) for k in m])

    def predict_and_jacobian(self, values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values = np.asarray(values, float)
        frames = self._chain_for(values).frames(self.layout.geometry(values))
        offset = self._base_mm.T + frames.position_mm - values[ANCHOR][:, None]  # (3, N)
        d = np.sqrt(np.sum(offset**2, axis=0))
        u = offset / d
        scale, exit_s = self._sensor(values)
        su = exit_s @ u
        e = np.sum(u * su, axis=0)
        w = (1.0 + scale) * u - 2.0 * (su - e * u) / d
        link_jac, hook_jac = directional_jacobian(frames, w)
        n = self.n_poses
        flat = link_jac.reshape(30, n)
        jac = np.zeros((self.n_values, n))
        jac[:24] = flat[self._link_rows]
        jac[HOOK] = hook_jac
        jac[ANCHOR] = -w
        jac[CABLE_ZERO] = 1.0
        if self.terms.has_joint_terms:
            jac[N_PARAMETERS:] += np.einsum("jn,njk->kn", flat[self._theta_rows], self.basis)
        if self._scale is not None:
            jac[self._scale] = d
        if self._exit is not None:
            jac[self._exit] = -fam.exit_basis(u)
        return (1.0 + scale) * d - e + values[CABLE_ZERO], jac.T


def cable_model(layout: ParameterLayout, data: PoseData, kind: ModelKind,
                terms: TermSet | None = None) -> CableModel:
    """The geometric `CableModel`, or the `TermModel` when `terms` has families."""
    if terms is None or not terms.families:
        return CableModel(layout, data, kind)
    return TermModel(layout, data, kind, terms)
