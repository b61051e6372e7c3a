"""The parameters rule: no identified deviation beyond PRIOR_SIGMAS prior sigmas of nominal.

A parameter's prior sigma is its manufacturing tolerance (CAL.json `prior_sigma`). A
deviation of many tolerances is not a manufacturing error of a robot arm: the fit has moved
along a weakly determined direction (or absorbed an error the model lacks). The
certificate's verdict fails on it (`station.certificate.verdict`, rule `parameters`), and
`station compensate` refuses to apply such a calibration (`station.compensate.plausibility`);
both use this one rule.

A parameter record is a dict as in CAL.json `parameters` (name, deviation, unit,
identified, prior_sigma, in display units: mm, deg) with `plausible`: True within the rule,
False beyond it, None not judged (not identified, or no prior recorded).
"""

from __future__ import annotations

from typing import Any

PRIOR_SIGMAS = 5.0


def within_prior(deviation: float, prior_sigma: float) -> bool:
    """|deviation| <= PRIOR_SIGMAS * prior_sigma (same units)."""
    return abs(deviation) <= PRIOR_SIGMAS * prior_sigma


def judged(record: dict[str, Any]) -> dict[str, Any]:
    """The record with `plausible` set from its own deviation and prior_sigma (None: an
    unidentified parameter, or one without a prior)."""
    prior = record.get("prior_sigma")
    plausible = None
    if record.get("identified") and prior:
        plausible = within_prior(float(record["deviation"]), float(prior))
    return {**record, "plausible": plausible}


def beyond_prior(parameters: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Identified parameters whose record says they are beyond PRIOR_SIGMAS prior sigmas."""
    return [
        p
        for p in parameters
        if p["identified"] and p.get("prior_sigma") and p.get("plausible") is False
    ]
