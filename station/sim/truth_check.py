r"""The virtual cell's truth check of a calibration: cable lengths and 3D hook positions.

A cable residual alone cannot judge a calibration: one cable measures only along its own
direction, so a model can fit every length to noise while putting the hook millimetres
away across the cable. The cell knows where the hook truly is, so the check compares,
on fresh poses:

  - lengths: the calibration's predicted cable lengths against the true ones;
  - positions: the model's hook positions P_i (`CableModel.hook_positions_mm`) against the
    true hook positions Q_i, after the best rigid alignment of the two point sets,

        min_{R, t} sum_i |Q_i - (R P_i + t)|^2

    (Kabsch 1976; scipy.spatial.transform.Rotation.align_vectors on the centred sets).
    The alignment absorbs what a single cable cannot see and a user re-teaches anyway
    (the base frame's rotation about axis 1 and shift along it, a work object), so what
    remains is the shape error of the model over the workspace.

The fresh poses span the robot's reachable workspace within the cable range (the joint
limits less the margin, the wrist singularity, the cable range and clearance; not the
cell's box, which bounds where the plan may go): a calibration must hold where a user
will send the robot, not only where it was measured.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation

from station.identify.metrics import length_metrics
from station.model.calibration import Calibration
from station.model.data import PoseData
from station.plan.design import PlanSettings, candidate_pool

UNBOUNDED_BOX_MM = ((-math.inf,) * 3, (math.inf,) * 3)


def reachable_settings(settings: PlanSettings) -> PlanSettings:
    """The plan settings with the workspace box and base-axis radius lifted."""
    workspace = dataclasses.replace(
        settings.workspace,
        box_min_mm=UNBOUNDED_BOX_MM[0],
        box_max_mm=UNBOUNDED_BOX_MM[1],
        min_radius_mm=0.0,
    )
    return dataclasses.replace(settings, workspace=workspace)


def truth_joints(settings: PlanSettings, n: int, rng: np.random.Generator) -> np.ndarray:
    """`n` fresh poses (deg) over the reachable workspace within the cable range."""
    return candidate_pool(reachable_settings(settings), n, rng)


def aligned_distances_mm(model_mm: np.ndarray, true_mm: np.ndarray) -> np.ndarray:
    """|Q_i - (R P_i + t)| (N,) after the best rigid alignment of P (model) onto Q (true)."""
    p = np.asarray(model_mm, float)
    q = np.asarray(true_mm, float)
    p_mean, q_mean = p.mean(axis=0), q.mean(axis=0)
    rotation, _ = Rotation.align_vectors(q - q_mean, p - p_mean)
    return np.linalg.norm(q - q_mean - rotation.apply(p - p_mean), axis=1)


def position_3d_mm(
    calibration: Calibration, fresh: PoseData, true_hook_mm: np.ndarray
) -> dict[str, dict[str, float]]:
    """{"nominal", "calibrated"}: {rmse_mm, mean_abs_mm, max_mm} of the aligned 3D hook
    error on the fresh poses ("nominal": the "before" fit, nominal kinematics)."""
    model = calibration.cable_model(fresh)
    return {
        name: length_metrics(aligned_distances_mm(model.hook_positions_mm(values), true_hook_mm))
        for name, values in (
            ("nominal", calibration.base_values),
            ("calibrated", calibration.values),
        )
    }


def truth_check(
    calibration: Calibration, fresh: PoseData, true_hook_mm: np.ndarray
) -> dict[str, Any]:
    """What run-summary.json's truth_check.<model> holds: length figures against the true
    lengths (`calibrated`, `nominal`) and `position_3d_mm`."""
    nominal = calibration.predict_mm(fresh, calibrated=False)
    return {
        "calibrated": length_metrics(calibration.predict_mm(fresh) - fresh.length_mm),
        "nominal": length_metrics(nominal - fresh.length_mm),
        "position_3d_mm": position_3d_mm(calibration, fresh, true_hook_mm),
    }
