"""No correction a real robot could not need: the calibration's parameters and each target's
correction against what a robot of its kind plausibly needs.

Two refusals, both overridden by `--force` (and then named in Compensated.mod):

  calibration  an identified parameter beyond PRIOR_SIGMAS prior sigmas of nominal (the
               certificate's parameters rule, `station.model.plausibility`): the whole
               calibration is refused (`ImplausibleCalibration`, exit 1)
  target       a correction larger than the robot file's `[plausible_correction]`: at the
               flange (mm, as the nominal controller sees it) or at any joint (deg): the
               target's status is "implausible", it is not written

A correction is a command to a real robot; one larger than such a robot can need means
the calibration is wrong, not the robot.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from station.errors import StationError
from station.model.calibration import Calibration
from station.model.plausibility import PRIOR_SIGMAS, beyond_prior, judged
from station.robots import PlausibleCorrection


class ImplausibleCalibration(StationError):
    """The calibration fails the parameters rule: refused outright (exit 1, not 2: the
    input is well formed, the calibration is wrong)."""

    exit_code = 1


def implausible_parameters(calibration: Calibration) -> list[dict[str, Any]]:
    """The calibration's parameter records (CAL.json `parameters`, display units) that
    fail the parameters rule; [] when all pass or no prior is recorded."""
    return beyond_prior([judged(p) for p in calibration.to_json()["parameters"]])


def _parameter_text(p: dict[str, Any]) -> str:
    unit = p["unit"]
    limit = PRIOR_SIGMAS * float(p["prior_sigma"])
    return f"{p['name']} {p['deviation']:+.3f} {unit} (limit {limit:.3g} {unit})"


def calibration_refusal(calibration: Calibration) -> str:
    """Why the calibration may not be applied ("" when it may): the parameters beyond
    their tolerance, in one line."""
    beyond = implausible_parameters(calibration)
    if not beyond:
        return ""
    return (f"{len(beyond)} parameter(s) beyond {PRIOR_SIGMAS:g} prior sigmas of nominal "
            "(the certificate's parameters rule): "
            + ", ".join(_parameter_text(p) for p in beyond))


def check_calibration(calibration: Calibration, name: str, force: bool) -> str:
    """The refusal (kept for the module's header when `force` overrides it; "" when the
    calibration passes); without `force` ImplausibleCalibration naming the file `name`,
    the parameters and what to do."""
    refusal = calibration_refusal(calibration)
    if refusal and not force:
        raise ImplausibleCalibration(
            f"{name}: refused: {refusal}; the calibration is wrong, not the robot: "
            "recalibrate (station identify), or override with station compensate --force")
    return refusal


def target_problems(limit: PlausibleCorrection | None, correction_mm: np.ndarray,
                    correction_deg: np.ndarray, rows: np.ndarray) -> list[tuple[int, str]]:
    """(row, text) for each computed target whose flange correction exceeds
    `limit.flange_mm` or some joint's correction `limit.joint_deg` (no limit: none)."""
    if limit is None:
        return []
    out = []
    for row in rows:
        parts = []
        if np.isfinite(correction_mm[row]) and correction_mm[row] > limit.flange_mm:
            parts.append(f"the flange correction {correction_mm[row]:.3f} mm "
                         f"(limit {limit.flange_mm:g} mm)")
        dq = np.abs(correction_deg[row])
        if np.all(np.isfinite(dq)) and dq.max() > limit.joint_deg:
            axis = int(np.argmax(dq))
            parts.append(f"joint {axis + 1} correction {correction_deg[row, axis]:+.3f} deg "
                         f"(limit {limit.joint_deg:g} deg)")
        if parts:
            out.append((int(row), " and ".join(parts) + " beyond the robot file's "
                        "[plausible_correction]: more than a robot of its kind needs (the "
                        "calibration is likely wrong)"))
    return out
