r"""Model adequacy: does the fit explain the cable lengths down to the noise of the measurement?

A fit whose residual is many times the measurement's noise is not a calibration, whatever
its cross-validated figure: something the model does not contain (a set-up change during
the collection, an error source outside the model, a wrong hook offset) is being
absorbed by its parameters. The test compares the residuals r_i of the poses kept with
the variance the measurement chain alone gives each pose,

    v_i = sigma_s^2 + sigma_rp^2 + sum_j (dL_i/dq_j)^2 h_q^2 / 12
                                 + h_x^2 / 12   (cartesian model)
                                 + h_L^2 / 12,

sigma_s the sensor's noise on a pose's length (the spread of its repeated readings over
the root of their number, from the session's raw samples; or `--sensor-sigma`), sigma_rp
the robot's pose repeatability RP (robot file, ISO 9283) as a 3D scatter (RP / 3.617
along any direction), h_q, h_x and h_L the resolutions the joint angles, the
controller's flange position and the lengths were read to (found from the data: the
largest step all values are multiples of; uniform rounding error h^2 / 12), dL_i/dq_j how
the model's prediction moves with a joint reading (in the cartesian model only through
the hook's lever and the deviations, the controller's position holds the rest). With
reference visits (`station plan --reference-every`) their scatter about the drift is a
direct estimate of sigma_s^2 + sigma_rp^2 and takes their place when at least
MIN_VISITS were kept. Then

    chi2 / dof = sum_i r_i^2 / v_i / (N - gamma),

gamma the parameters the data fit, and the fit is adequate when chi2 / dof <=
ADEQUATE_CHI2: what the model leaves unexplained is at most as large as the noise itself
(residual^2 <= noise^2 + misfit^2 with misfit <= noise). Without a sensor figure (a CSV)
the test is not made: "sensor noise not known", never "adequate".
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from station.model.choices import ModelKind

ADEQUATE_CHI2 = 2.0
RP_PER_SIGMA = 3.617  # E|e| + 3 sd|e| of a 3D normal scatter e of sigma 1 per axis
MIN_VISITS = 6
RESOLUTIONS = (1.0, 0.5, 0.1, 0.05, 0.01, 0.005, 0.001, 0.0005, 0.0001)
ON_GRID_SHARE = 0.95  # of the values, multiples of a resolution within ON_GRID_TOL of it
ON_GRID_TOL = 1e-6


@dataclass(frozen=True)
class SensorNoise:
    """sigma of one pose's cable length from the sensor itself (None: not known), mm, and
    where the figure came from."""

    sigma_mm: float | None = None
    source: str = "not known"


def resolution_of(values: np.ndarray) -> float:
    """The largest step of RESOLUTIONS that (nearly) all `values` are multiples of (0:
    none, the values are not rounded)."""
    v = np.asarray(values, float).ravel()
    v = v[np.isfinite(v)]
    if v.size == 0:
        return 0.0
    for step in RESOLUTIONS:
        ratio = v / step
        on_grid = np.abs(ratio - np.round(ratio)) < ON_GRID_TOL * np.maximum(1.0, np.abs(ratio))
        if on_grid.mean() >= ON_GRID_SHARE:
            return step
    return 0.0


def session_sensor_noise(path: str | Path) -> SensorNoise:
    """The sensor's noise on a pose's length from a session's repeated readings: the
    median over the poses of (spread of the readings) / sqrt(number of readings)."""
    from station.session import read_session  # h5py: a CSV identification needs none

    session = read_session(path)
    spread = np.asarray(session.poses.length_spread_mm, float)
    count = np.asarray(session.poses.n_samples, float)
    good = np.isfinite(spread) & (count > 1)
    if not good.any():
        return SensorNoise()
    per_pose = spread[good] / np.sqrt(count[good])
    return SensorNoise(float(np.median(per_pose)),
                       f"the session's repeated readings: median spread / sqrt(n) over "
                       f"{int(good.sum())} poses")


def joint_reading_jacobian(predict: Callable[[np.ndarray], np.ndarray], joints_deg: np.ndarray,
                           step_deg: float = 1e-4) -> np.ndarray:
    """dL_i/dq_j (N, 6) mm/rad of a model's prediction `predict(joints_deg)` with respect
    to the joint readings (central differences)."""
    q = np.asarray(joints_deg, float)
    out = np.empty(q.shape)
    for j in range(q.shape[1]):
        up, down = q.copy(), q.copy()
        up[:, j] += step_deg
        down[:, j] -= step_deg
        out[:, j] = (predict(up) - predict(down)) / np.radians(2 * step_deg)
    return out


def readout_variance(model_kind: ModelKind, joints_deg: np.ndarray, cartesian_mm: np.ndarray | None,
                     length_mm: np.ndarray, joint_jacobian: np.ndarray) -> tuple[np.ndarray,
                                                                               dict[str, float]]:
    """v_readout (N,) mm^2 and the resolutions found {joints_deg, flange_mm, length_mm};
    `joint_jacobian` (N, 6) is dL/dq_j of the model's prediction (mm/rad)."""
    h_q = resolution_of(joints_deg)
    h_l = resolution_of(length_mm)
    h_x = resolution_of(cartesian_mm) if cartesian_mm is not None else 0.0
    variance = np.full(np.asarray(length_mm).shape, h_l**2 / 12.0)
    variance += np.sum(joint_jacobian**2, axis=1) * np.radians(h_q) ** 2 / 12.0
    if ModelKind(model_kind) is ModelKind.CARTESIAN:
        variance += h_x**2 / 12.0
    return variance, {"joints_deg": h_q, "flange_mm": h_x, "length_mm": h_l}


def assess(residuals_mm: np.ndarray, gamma: float, sensor: SensorNoise,
           repeatability_rp_mm: float | None, readout_var: np.ndarray,
           resolutions: dict[str, float], visits_sigma_mm: float | None = None,
           n_visits: int = 0) -> dict[str, Any]:
    """CAL.json `adequacy` (module docstring): chi2_per_dof, sensor_sigma_mm (the noise
    per pose, RMS), residual_sigma_mm, adequate, message, and how the noise was made up."""
    r = np.asarray(residuals_mm, float)
    dof = max(r.size - gamma, 1.0)
    residual_sigma = float(np.sqrt(r @ r / dof))
    repeat = (repeatability_rp_mm or 0.0) / RP_PER_SIGMA
    doc: dict[str, Any] = {"residual_sigma_mm": residual_sigma, "limit_chi2_per_dof": ADEQUATE_CHI2,
                           "readout_resolution": resolutions,
                           "repeatability_rp_mm": repeatability_rp_mm}
    if visits_sigma_mm is not None and n_visits >= MIN_VISITS:
        pose_var = visits_sigma_mm**2
        source = f"the scatter of {n_visits} reference visits about the drift"
    elif sensor.sigma_mm is not None:
        pose_var = sensor.sigma_mm**2 + repeat**2
        source = (f"{sensor.source}; with the robot's repeatability RP "
                  f"{repeatability_rp_mm or 0.0:g} mm")
    else:
        doc.update(chi2_per_dof=None, sensor_sigma_mm=None, adequate=False,
                   noise_source="not known",
                   message="sensor noise not known (the data record no repeated readings: give "
                           "--sensor-sigma MM); adequacy not judged")
        return doc
    variance = pose_var + np.asarray(readout_var, float)
    chi2 = float(np.sum(r**2 / variance) / dof)
    noise = float(np.sqrt(np.mean(variance)))
    adequate = chi2 <= ADEQUATE_CHI2
    if adequate:
        message = (f"the model explains the data: residual {residual_sigma:.4f} mm against "
                   f"{noise:.4f} mm of measurement noise (chi2/dof {chi2:.2f} <= "
                   f"{ADEQUATE_CHI2:g})")
    else:
        message = (f"the model does not explain the data: residual {residual_sigma:.4f} mm is "
                   f"{residual_sigma / noise:.1f}x the {noise:.4f} mm of measurement noise "
                   f"(chi2/dof {chi2:.1f} > {ADEQUATE_CHI2:g}); likely causes: a set-up change "
                   f"during the collection (a moved hook or anchor: see the outlier blocks), "
                   f"error sources outside the model (try --terms auto), or a wrong hook offset")
    doc.update(chi2_per_dof=chi2, sensor_sigma_mm=noise, adequate=adequate,
               noise_source=source, pose_noise_mm=float(np.sqrt(pose_var)), message=message)
    return doc
