r"""How well will a plan's poses calibrate the robot? The predicted aligned 3D hook error.

The MAP identification (`station.identify.prior`) of the free parameters theta (all but
the gauge-fixed ones) from n cable lengths with noise sigma_L and a Gaussian tolerance
prior of covariance S0 has, to first order about nominal, the posterior covariance

    S = ( J^T J / sigma_L^2 + S0^-1 )^-1,       J = dL / dtheta  (n x p, the plan's poses)

(Tarantola, "Inverse Problem Theory", 2005, ch. 3; the Laplace approximation the fit
reports as its parameter sigmas). A hook position over the workspace moves by
dP_k = G_k dtheta (G = dP / dtheta by central differences, M poses). The truth check
judges a calibration after the best rigid alignment of the model's hook positions to the
true ones (`station.sim.truth_check`), which removes the six rigid motions of the whole
point set; to first order that is the projection

    e = (I - R R^+) G dtheta,      R = [ I_3, -[P_k - c]x ]_k   (3M x 6, c the centroid)

and the predicted RMS aligned 3D error is the RMS posterior predictive sigma

    sigma_3D^2 = trace( (I - R R^+) G S G^T (I - R R^+) ) / M  +  sigma_read^2

where sigma_read is what the model's own input adds at each new pose: the cartesian
model starts from the controller's flange position, rounded to r on each axis, which
puts 3 r^2 / 12 into the mean squared 3D error (sigma_read = r / 2).

The workspace poses are those the truth check samples: the reachable workspace within the
cable range (the cell's box lifted), seeded. sigma_L is the noise of one pose's cable
length in the model the cell identifies with (cartesian: the controller's flange position
rounded to its resolution r, sigma_L^2 = sigma_sensor^2 / n_samples + r^2 / 12).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from station.identify.prior import GeometrySigma, gauge_fixed, tolerance_sigma
from station.model.data import PoseData
from station.model.measurement import CableModel
from station.model.parameters import N_PARAMETERS, ParameterLayout
from station.plan.design import _nominal_values, candidate_pool, identification_jacobian
from station.robots import load_robot

WORKSPACE_POSES = 300
WORKSPACE_SEED = 20261215
STEP_MM, STEP_RAD = 1e-3, 1e-6  # central-difference steps of dP/dtheta


def length_sigma_mm(sensor_sigma_mm: float, n_samples: int, flange_resolution_mm: float
                    ) -> float:
    """sigma_L of one pose's length in the cartesian model (module docstring)."""
    return math.sqrt(sensor_sigma_mm**2 / max(n_samples, 1) + flange_resolution_mm**2 / 12.0)


def workspace_poses(settings, n: int = WORKSPACE_POSES, seed: int = WORKSPACE_SEED
                    ) -> np.ndarray:
    """Poses (deg) over the reachable workspace within the cable range, as the truth check
    samples them (the box and the base-axis radius lifted)."""
    ws = dataclasses.replace(settings.workspace, box_min_mm=(-math.inf,) * 3,
                             box_max_mm=(math.inf,) * 3, min_radius_mm=0.0)
    return candidate_pool(dataclasses.replace(settings, workspace=ws), n,
                          np.random.default_rng(seed))


def _position_jacobian(model, values: np.ndarray, free: np.ndarray,
                       layout: ParameterLayout) -> np.ndarray:
    """dP/dtheta over the free parameters, (3M, p), by central differences."""
    angles = {layout.names.index(name) for name in layout.names
              if name.startswith(("alpha", "theta", "beta"))}
    columns = []
    for k in free:
        step = STEP_RAD if k in angles else STEP_MM
        up, down = values.copy(), values.copy()
        up[k] += step
        down[k] -= step
        columns.append(((model.hook_positions_mm(up) - model.hook_positions_mm(down))
                        / (2 * step)).reshape(-1))
    return np.stack(columns, axis=1)


def _remove_rigid_motions(g: np.ndarray, positions_mm: np.ndarray) -> np.ndarray:
    """(I - R R^+) G: what is left of each column after the best small rigid motion."""
    centred = positions_mm - positions_mm.mean(axis=0)
    m = centred.shape[0]
    rigid = np.zeros((m, 3, 6))
    rigid[:, :, :3] = np.eye(3)
    x, y, z = centred.T
    # omega x p = -[p]x omega
    rigid[:, 0, 4], rigid[:, 0, 5] = z, -y
    rigid[:, 1, 3], rigid[:, 1, 5] = -z, x
    rigid[:, 2, 3], rigid[:, 2, 4] = y, -x
    rigid = rigid.reshape(3 * m, 6)
    coefficients, *_ = np.linalg.lstsq(rigid, g, rcond=None)
    return g - rigid @ coefficients


def readout_sigma_mm(flange_resolution_mm: float) -> float:
    """sigma_read of the cartesian model: the flange position rounded on 3 axes."""
    return math.sqrt(3.0 * flange_resolution_mm**2 / 12.0)


def predicted_position_sigma_mm(joints_deg: np.ndarray, settings, *, length_sigma: float,
                                geometry_sigma: GeometrySigma | None = None,
                                workspace_deg: np.ndarray | None = None,
                                readout_sigma: float = 0.0) -> float:
    """sigma_3D (mm) of a plan's poses (module docstring). settings: a PlanSettings."""
    robot = load_robot(settings.robot)
    layout = ParameterLayout.for_robot(robot)
    free = np.setdiff1d(np.arange(N_PARAMETERS), gauge_fixed(layout))
    prior = tolerance_sigma(layout, geometry_sigma or GeometrySigma())[free]
    jac = identification_jacobian(joints_deg, settings, layout)[:, free]
    information = jac.T @ jac / length_sigma**2 + np.diag(1.0 / prior**2)
    posterior = np.linalg.inv(information)
    workspace = workspace_poses(settings) if workspace_deg is None else workspace_deg
    model = CableModel(layout, PoseData(workspace, np.ones(workspace.shape[0])), "joints")
    values = _nominal_values(settings)
    g = _position_jacobian(model, values, free, layout)
    aligned = _remove_rigid_motions(g, model.hook_positions_mm(values))
    factor = np.linalg.cholesky(0.5 * (posterior + posterior.T))
    parameters = float(np.sum((aligned @ factor) ** 2) / workspace.shape[0])
    return math.sqrt(parameters + readout_sigma**2)
