"""A calibration that is exactly a virtual cell's truth, for compensation tests.

Compensating with the truth itself makes the expected answer exact: the corrected joints
put the cell's true TCP where the nominal model put it.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from station.model.calibration import Calibration
from station.model.digest import with_digest
from station.model.envelope import Envelope
from station.sim.truth import CellTruth, make_truth


def truth(seed: int = 0) -> CellTruth:
    return make_truth(seed, [400.0, -300.0, 0.0], [25.0, 0.0, 45.0], -50.0)


def truth_calibration(seed: int = 0, envelope: Envelope | None = None) -> Calibration:
    return calibration_of(truth(seed), envelope)


def calibration_of(t: CellTruth, envelope: Envelope | None = None) -> Calibration:
    """The calibration whose parameters are exactly the cell truth `t`'s (its robot's)."""
    return Calibration(
        method="truth", model="joints", robot=t.layout.robot.key, n_poses=120,
        values=t.values.copy(),
        base_values=t.nominal_values.copy(), sigma=np.full(31, np.nan),
        identified=np.ones(31, bool), held={},
        metrics={"before": None, "after": None, "cv": None},
        residuals_before_mm=np.zeros(0), residuals_after_mm=np.zeros(0), cv_residuals_mm=None,
        outliers=[], condition_number=1.0, elapsed_s=0.0, envelope=envelope,
    )


def write_truth_calibration(
    path: Path, seed: int = 0, serial: str = "virtual-0", envelope: Envelope | None = None
) -> Path:
    doc = truth_calibration(seed, envelope).to_json()
    doc["robot_serial"] = serial
    path.write_text(json.dumps(with_digest(doc), indent=2) + "\n", encoding="utf-8")
    return path
