"""Do new poses come from the cell a calibration was made on? Fit its anchor to them.

A calibration's cable anchor P0 and cable zero l0 belong to the cell: where the sensor is
mounted. On poses of the same cell, fitting P0 and l0 again with the calibration's
kinematics held barely moves them; on another cell's poses they move by about the distance
between the two sensors' mounts, and the calibrated residuals, large as they are, are
another set-up's, not the robot's. `station evaluate` warns when the anchor moves by more
than `FOREIGN_ANCHOR_SHIFT_MM` (the figures it rests on: docs/methods.md, "Another cell's
poses").
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from station.identify.calibrate import NUISANCE
from station.identify.methods.slm import estimate
from station.identify.problem import Problem
from station.model.data import PoseData
from station.model.measurement import CableModel
from station.model.parameters import ANCHOR, CABLE_ZERO, N_PARAMETERS

FOREIGN_ANCHOR_SHIFT_MM = 25.0  # a mount moved this far is another set-up
MIN_POSES = 6  # four parameters (P0, l0) need a few more poses than that to be fitted


@dataclass(frozen=True)
class AnchorRefit:
    """The anchor and cable zero fitted to new poses, against the calibration's (mm)."""

    anchor_mm: np.ndarray
    cable_zero_mm: float
    anchor_shift_mm: float
    cable_zero_shift_mm: float
    rmse_mm: float  # the calibration as it is
    refit_rmse_mm: float  # with the anchor and cable zero fitted to these poses

    @property
    def foreign(self) -> bool:
        return self.anchor_shift_mm > FOREIGN_ANCHOR_SHIFT_MM

    def to_json(self) -> dict[str, Any]:
        return {
            "anchor_mm": [float(v) for v in self.anchor_mm],
            "cable_zero_mm": self.cable_zero_mm,
            "anchor_shift_mm": self.anchor_shift_mm,
            "cable_zero_shift_mm": self.cable_zero_shift_mm,
            "rmse_mm": self.rmse_mm,
            "refit_rmse_mm": self.refit_rmse_mm,
            "foreign_above_mm": FOREIGN_ANCHOR_SHIFT_MM,
            "foreign": self.foreign,
        }

    def warning(self) -> str:
        """The one line `evaluate` prints for foreign poses ("" otherwise)."""
        if not self.foreign:
            return ""
        return (f"warning: these poses look like another cell's: fitting the cable anchor to "
                f"them moves it {self.anchor_shift_mm:.1f} mm from the calibration's (the "
                f"cable zero {self.cable_zero_shift_mm:+.1f} mm) and the RMSE falls from "
                f"{self.rmse_mm:.4f} mm to {self.refit_rmse_mm:.4f} mm; the calibration holds "
                "for the set-up it was measured on only")


def refit_anchor(calibration: Any, data: PoseData) -> AnchorRefit | None:
    """Fit the anchor and cable zero of `calibration` (station.model.calibration) to `data`,
    the kinematics and hook held; None with fewer than MIN_POSES poses."""
    if data.n_poses < MIN_POSES:
        return None
    model = CableModel(calibration.layout, data, calibration.model)
    values = np.asarray(calibration.values, float)
    problem = Problem(model, data.length_mm, NUISANCE, values, np.ones(N_PARAMETERS))
    fitted = values.copy()
    fitted[NUISANCE] = estimate(problem, values[NUISANCE]).x
    as_is = model.predict(values) - data.length_mm
    refit = model.predict(fitted) - data.length_mm
    return AnchorRefit(
        anchor_mm=fitted[ANCHOR],
        cable_zero_mm=float(fitted[CABLE_ZERO]),
        anchor_shift_mm=float(np.linalg.norm(fitted[ANCHOR] - values[ANCHOR])),
        cable_zero_shift_mm=float(fitted[CABLE_ZERO] - values[CABLE_ZERO]),
        rmse_mm=float(np.sqrt(np.mean(as_is**2))),
        refit_rmse_mm=float(np.sqrt(np.mean(refit**2))),
    )
