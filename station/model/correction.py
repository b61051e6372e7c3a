r"""Non-parametric length corrections on top of the kinematic model, and their JSON.

A correction c(q) is added to the model's predicted cable length: L = L_model(q) + c(q).
The only kind so far is `rbf` (the paper's comparator M5): a radial basis function
interpolant over the joint angles (deg), scipy.interpolate.RBFInterpolator,

    c(q) = sum_j w_j phi(|q - q_j|) + p(q),    phi(r) = r^2 log r  (thin-plate spline),

p a polynomial of degree 1, with smoothing s (the fit minimises the residual plus
s times the bending energy; s = 0 interpolates). The JSON keeps the training points,
their target values and the settings, and reading it refits the same interpolant
(deterministic: a linear solve), so a file always gives back the predictions it was
written with and depends on no private scipy state.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import scipy  # its submodules load on first use: interpolate when a correction is built

RBF_KIND = "rbf"


class RBFCorrection:
    """c(q) from an RBF interpolant over the joint angles (deg) -> mm."""

    def __init__(
        self,
        joints_deg: np.ndarray,
        correction_mm: np.ndarray,
        kernel: str = "thin_plate_spline",
        smoothing: float = 0.0,
        epsilon: float | None = None,
        degree: int = 1,
    ):
        self.joints_deg = np.asarray(joints_deg, float)
        self.correction_mm = np.asarray(correction_mm, float)
        if self.joints_deg.ndim != 2 or self.joints_deg.shape[0] != self.correction_mm.size:
            raise ValueError(
                f"rbf correction: {self.joints_deg.shape} joint rows for "
                f"{self.correction_mm.size} values"
            )
        self.kernel = kernel
        self.smoothing = float(smoothing)
        self.epsilon = None if epsilon is None else float(epsilon)
        self.degree = int(degree)
        kwargs: dict[str, Any] = {} if self.epsilon is None else {"epsilon": self.epsilon}
        self._interpolant = scipy.interpolate.RBFInterpolator(
            self.joints_deg,
            self.correction_mm,
            kernel=self.kernel,
            smoothing=self.smoothing,
            degree=self.degree,
            **kwargs,
        )

    def predict_mm(self, joints_deg: np.ndarray) -> np.ndarray:
        """Length correction (N,) in mm for joint angles (N, 6) in deg."""
        joints = np.atleast_2d(np.asarray(joints_deg, float))
        return self._interpolant(joints)

    def to_json(self) -> dict[str, Any]:
        return {
            "kind": RBF_KIND,
            "input": "joints_deg",
            "output": "length_mm",
            "kernel": self.kernel,
            "smoothing": self.smoothing,
            "epsilon": self.epsilon,
            "degree": self.degree,
            "joints_deg": self.joints_deg.tolist(),
            "correction_mm": self.correction_mm.tolist(),
        }


def correction_from_json(doc: dict[str, Any]) -> RBFCorrection:
    """The correction a calibration JSON holds; ValueError/KeyError/TypeError if malformed
    (station.model.calibration turns those into one-line StationErrors naming the file)."""
    if not isinstance(doc, dict):
        raise TypeError("correction must be a JSON object")
    kind = doc.get("kind")
    if kind != RBF_KIND:
        raise ValueError(f"unknown correction kind {kind!r} (known: {RBF_KIND})")
    try:
        return RBFCorrection(
            joints_deg=np.array(doc["joints_deg"], float),
            correction_mm=np.array(doc["correction_mm"], float),
            kernel=str(doc["kernel"]),
            smoothing=float(doc["smoothing"]),
            epsilon=None if doc.get("epsilon") is None else float(doc["epsilon"]),
            degree=int(doc.get("degree", 1)),
        )
    except np.linalg.LinAlgError as exc:
        raise ValueError(f"rbf correction cannot be rebuilt ({exc})") from None
