r"""The model discrepancy: what the physical cable model cannot explain, kept apart from it.

Kennedy & O'Hagan ("Bayesian calibration of computer models", J. R. Stat. Soc. B 63,
2001) write a measurement as the physical model plus a discrepancy plus noise,

    L_i = L_model(q_i; theta) + delta(q_i) + e_i,     e_i ~ N(0, sigma_L^2),
    delta ~ GP(0, s^2 k(q, q')),   k(q, q') = exp(-|q - q'|^2 / (2 l^2))   (q in deg),

so a smooth error the physical model lacks is absorbed by delta instead of bending the
link lengths (Brynjarsdottir & O'Hagan, "Learning about physical parameters: the
importance of model discrepancy", Inverse Problems 30, 2014, show that without delta
the physical parameters go wherever the missing error pulls them).

Given the training poses X, their physical residuals y = L_measured - L_model and
C = s^2 K(X, X) + sigma_L^2 I, the discrepancy at a new pose q is Gaussian with

    mean(q) = s^2 k(q, X) C^-1 y,     var(q) = s^2 - s^4 k(q, X) C^-1 k(X, q)

(Rasmussen & Williams, "Gaussian Processes for Machine Learning", 2006, eq. 2.25-2.26).
Far from the training poses k(q, X) -> 0: the correction decays to the physical model
and its sigma grows to s, the size of what the model cannot explain. The JSON keeps
the training joints, their residuals and the hyperparameters; reading it solves the
same linear system again (deterministic), as `correction.RBFCorrection` does.

A calibration adds delta inside its envelope only (`Calibration.predict_mm`): beyond the
poses it was conditioned on its mean extrapolates their last trend before it decays.
delta is a cable length, a scalar along the cable: it has no 3D part a robot could be
moved by, so compensation uses the physical model alone (docs/methods.md).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

DISCREPANCY_KIND = "gp"


def kernel(a_deg: np.ndarray, b_deg: np.ndarray, length_scale_deg: float) -> np.ndarray:
    """k(a, b) (M, N): the squared-exponential kernel over joint angles in deg."""
    a = np.atleast_2d(np.asarray(a_deg, float))
    b = np.atleast_2d(np.asarray(b_deg, float))
    d2 = np.sum(a**2, 1)[:, None] + np.sum(b**2, 1)[None, :] - 2.0 * a @ b.T
    return np.exp(-0.5 * np.clip(d2, 0.0, None) / length_scale_deg**2)


@dataclass(frozen=True)
class Discrepancy:
    """delta(q) of the module docstring, conditioned on its training poses."""

    amplitude_mm: float  # s
    length_scale_deg: float  # l
    noise_mm: float  # sigma_L
    joints_deg: np.ndarray  # (N, 6) training poses
    residual_mm: np.ndarray  # (N,) y = measured - physical model there
    log_evidence_gain: float = 0.0  # ln E with delta minus ln E without it
    _solved: dict = field(default_factory=dict, repr=False, compare=False)

    def _factor(self) -> tuple[np.ndarray, np.ndarray]:
        """(Cholesky factor of C, C^-1 y), solved once."""
        if "chol" not in self._solved:
            n = self.residual_mm.size
            c = (self.amplitude_mm**2 * kernel(self.joints_deg, self.joints_deg,
                                               self.length_scale_deg)
                 + self.noise_mm**2 * np.eye(n))
            chol = np.linalg.cholesky(c)
            alpha = np.linalg.solve(chol.T, np.linalg.solve(chol, self.residual_mm))
            self._solved.update(chol=chol, alpha=alpha)
        return self._solved["chol"], self._solved["alpha"]

    def _cross(self, joints_deg: np.ndarray) -> np.ndarray:
        return self.amplitude_mm**2 * kernel(joints_deg, self.joints_deg, self.length_scale_deg)

    def predict_mm(self, joints_deg: np.ndarray) -> np.ndarray:
        """mean(q) (M,) mm: the length the physical model misses at each pose (M, 6) deg."""
        _, alpha = self._factor()
        return self._cross(joints_deg) @ alpha

    def sigma_mm(self, joints_deg: np.ndarray) -> np.ndarray:
        """sqrt(var(q)) (M,) mm: how well the discrepancy is known at each pose; it grows
        to the amplitude s away from the training poses."""
        chol, _ = self._factor()
        cross = self._cross(joints_deg)
        v = np.linalg.solve(chol, cross.T)
        var = self.amplitude_mm**2 - np.sum(v**2, axis=0)
        return np.sqrt(np.clip(var, 0.0, None))

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": DISCREPANCY_KIND,
            "input": "joints_deg",
            "output": "length_mm",
            "kernel": "squared exponential over the joint angles",
            "amplitude_mm": float(self.amplitude_mm),
            "length_scale_deg": float(self.length_scale_deg),
            "noise_mm": float(self.noise_mm),
            "log_evidence_gain": float(self.log_evidence_gain),
            "joints_deg": np.asarray(self.joints_deg, float).tolist(),
            "residual_mm": np.asarray(self.residual_mm, float).tolist(),
        }


def discrepancy_from_json(doc: Any) -> Discrepancy:
    """The discrepancy a calibration JSON holds; ValueError/KeyError/TypeError if
    malformed (station.model.calibration turns those into one-line StationErrors)."""
    if not isinstance(doc, dict):
        raise TypeError("discrepancy must be a JSON object")
    if doc.get("kind") != DISCREPANCY_KIND:
        raise ValueError(f"unknown discrepancy kind {doc.get('kind')!r} (known: "
                         f"{DISCREPANCY_KIND})")
    joints = np.array(doc["joints_deg"], float)
    residual = np.array(doc["residual_mm"], float)
    if joints.ndim != 2 or joints.shape[1] != 6 or joints.shape[0] != residual.size:
        raise ValueError(f"discrepancy: {joints.shape} joint rows for {residual.size} values")
    values = [float(doc[k]) for k in ("amplitude_mm", "length_scale_deg", "noise_mm")]
    if not all(np.isfinite(v) and v > 0 for v in values):
        raise ValueError("discrepancy: amplitude_mm, length_scale_deg and noise_mm must be > 0")
    return Discrepancy(*values, joints, residual, float(doc.get("log_evidence_gain", 0.0)))
