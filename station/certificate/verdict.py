"""The certificate's verdict: four stated rules, each held or not, and PASS / FAIL / INCOMPLETE.

Rules (the first page prints them with the outcome of each):
  identity     the robot and sensor are identified: robot serial, controller, sensor
               serial, the date and time of the measurement (pose timestamps), operator
  parameters   every identified parameter lies within PRIOR_SIGMAS prior sigmas of nominal
               (the prior: each parameter's manufacturing tolerance, CAL.json `prior_sigma`;
               the rule itself is station.model.plausibility's, which compensate applies too)
  cv_rmse      the cross-validated RMSE of the cable length <= the acceptance threshold
  validation   a validation session is attached and its compensated distance error (RMSE of
               measured minus expected cable length at fresh poses) <= the same threshold
  adequacy     the model explains the data (CAL.json `adequacy`: residual within the
               measurement's noise, `station.identify.adequacy`) and no block of
               consecutive outlier poses says the set-up changed during the collection
               (noise not known and no block: not judged, INCOMPLETE)

Verdict: FAIL when a measurable rule (parameters, cv_rmse, validation, adequacy) fails,
naming each;
otherwise INCOMPLETE when the identity is incomplete or no validation is attached (an
engineering run); otherwise PASS. `station certify` exits 0 on PASS, 1 on FAIL or INCOMPLETE.
"""

from __future__ import annotations

from typing import Any

from station.model.plausibility import PRIOR_SIGMAS, beyond_prior

MEASURABLE_RULES = ("parameters", "cv_rmse", "validation", "adequacy")

RULE_TEXT = {
    "identity": "robot serial, controller, sensor serial, date and time of measurement and "
    "operator are recorded",
    "parameters": f"every identified parameter lies within {PRIOR_SIGMAS:g} prior sigmas of "
    "nominal",
    "cv_rmse": "cross-validated RMSE of the cable length <= the acceptance threshold",
    "validation": "a validation session is attached and its compensated distance error "
    "(RMSE) <= the acceptance threshold",
    "adequacy": "the model explains the data (residual within the measurement's noise) and "
    "no block of outlier poses shows a set-up change",
}


# What to do about a rule that does not hold (held False) or cannot be judged (None), at
# the command line and on the PDF (the TUI words its own, naming its screens).
RULE_ADVICE = {
    "identity": "enter the serial numbers and the controller in the cell file's [identity] "
                "and collect again (the session records them)",
    "parameters": "check the cell file's geometry (anchor, hook, cable zero) and the robot "
                  "model, then collect again",
    "cv_rmse": "look for bad poses (station identify lists the outliers), check the cable, "
               "the hook and the fixture, then collect again (more poses help)",
    "validation": "the compensated error at fresh poses is above the limit: check the "
                  "set-up, identify again and validate again",
    "adequacy": "the model leaves more than the sensor's noise, or the set-up changed during "
                "the collection: check the cell (hook, anchor, cable) and collect again",
}
NO_VALIDATION_ADVICE = ("validate the calibration on fresh poses (station validate "
                        "--config CELL.toml DIR/calibration.json --out V.json), then certify "
                        "again with --validation V.h5")
NO_OPERATOR_ADVICE = ("add the operator who collected it: station certify SESSION.h5 "
                      "--operator NAME (the certificate says it was added at certification)")
NOT_JUDGED_ADVICE = ("give the sensor's noise (station identify --sensor-sigma MM) or "
                     "collect with repeated readings per pose")


def shown_detail(rule: dict[str, Any]) -> str:
    """A rule's detail as shown (the stored "all within" of the parameters rule, which a
    certificate's content keeps as issued, said in full)."""
    if rule["id"] == "parameters" and rule["detail"] == "all within":
        return f"all within {PRIOR_SIGMAS:g} prior sigmas of nominal"
    return str(rule["detail"])


def advice(rule: dict[str, Any]) -> str:
    """What to do about `rule` ("" when it held)."""
    if rule["held"] is True:
        return ""
    if rule["id"] == "validation" and rule["held"] is None:
        return NO_VALIDATION_ADVICE
    if rule["id"] == "adequacy" and rule["held"] is None:
        return NOT_JUDGED_ADVICE
    if rule["id"] == "identity" and rule["detail"].endswith("not recorded: operator"):
        return NO_OPERATOR_ADVICE
    if rule["id"] == "identity" and "operator" in rule["detail"]:
        return RULE_ADVICE["identity"] + "; or, for the operator alone, " + NO_OPERATOR_ADVICE
    return RULE_ADVICE[rule["id"]]


def missing_identity(identity: dict[str, Any], time_span: dict[str, Any]) -> list[str]:
    """The identity items the verdict needs that the session does not record."""
    robot, sensor = identity.get("robot") or {}, identity.get("sensor") or {}
    wanted = [
        ("robot serial", robot.get("serial")),
        ("controller", robot.get("controller")),
        ("sensor serial", sensor.get("serial")),
        ("date and time of measurement", time_span.get("start_utc")),
        ("operator", identity.get("operator")),
    ]
    return [name for name, value in wanted if not str(value or "").strip()]


def judge(
    identity: dict[str, Any],
    time_span: dict[str, Any],
    parameters: list[dict[str, Any]],
    cv_rmse_mm: float,
    threshold_mm: float,
    validation: dict[str, Any] | None,
    adequacy: dict[str, Any] | None = None,
    outlier_blocks: list | None = None,
) -> dict[str, Any]:
    """{verdict, rules: [{id, rule, held (True/False/None = not applicable), detail}],
    failed: [rule ids], incomplete: [rule ids]}. `adequacy`: CAL.json's (None: a
    calibration from before the test, not judged); `outlier_blocks`: its [first, last]
    rows."""
    rules = []
    missing = missing_identity(identity, time_span)
    rules.append(_rule("identity", not missing,
                       "complete" if not missing else "not recorded: " + ", ".join(missing)))
    implausible = beyond_prior(parameters)
    rules.append(_rule(
        "parameters", not implausible,
        "all within" if not implausible else f"{len(implausible)} beyond {PRIOR_SIGMAS:g} prior "
        "sigmas: " + ", ".join(p["name"] for p in implausible)))
    rules.append(_rule("cv_rmse", cv_rmse_mm <= threshold_mm,
                       f"{cv_rmse_mm:.4f} mm {'<=' if cv_rmse_mm <= threshold_mm else '>'} "
                       f"{threshold_mm:.4f} mm"))
    figure = validation_figure_mm(validation)
    if figure is None:
        rules.append(_rule("validation", None, "no validation session attached"))
    else:
        ok = figure <= threshold_mm
        rules.append(_rule("validation", ok, f"compensated distance error {figure:.4f} mm "
                                             f"{'<=' if ok else '>'} {threshold_mm:.4f} mm"))
    rules.append(_adequacy_rule(adequacy, outlier_blocks or []))
    failed = [r["id"] for r in rules if r["id"] in MEASURABLE_RULES and r["held"] is False]
    incomplete = [r["id"] for r in rules if r["held"] is not True and r["id"] not in failed]
    verdict = "FAIL" if failed else "INCOMPLETE" if incomplete else "PASS"
    return {"verdict": verdict, "rules": rules, "failed": failed, "incomplete": incomplete}


def _adequacy_rule(adequacy: dict[str, Any] | None, blocks: list) -> dict[str, Any]:
    if adequacy is None:
        return _rule("adequacy", None, "not assessed (a calibration from before the test)")
    if adequacy.get("chi2_per_dof") is None and not blocks:  # no noise figure: not judged
        return _rule("adequacy", None, str(adequacy.get("message", "sensor noise not known")))
    problems = []
    if adequacy.get("chi2_per_dof") is not None and not adequacy.get("adequate"):
        problems.append(str(adequacy.get("message", "the model does not explain the data")))
    if blocks:
        problems.append("the set-up changed during the collection: outlier block(s) at rows "
                        + ", ".join(f"{a}-{b}" for a, b in blocks))
    if problems:
        return _rule("adequacy", False, "; ".join(problems))
    return _rule("adequacy", True, str(adequacy.get("message", "")))


def validation_figure_mm(validation: dict[str, Any] | None) -> float | None:
    """The validation's compensated distance error RMSE, mm (None: no validation)."""
    if not validation:
        return None
    value = (validation.get("compensated") or {}).get("rmse_mm")
    return None if value is None else float(value)


def _rule(rule_id: str, held: bool | None, detail: str) -> dict[str, Any]:
    return {"id": rule_id, "rule": RULE_TEXT[rule_id], "held": held, "detail": detail}


def outcome_text(rule: dict[str, Any]) -> str:
    """How a rule came out, in a word: held, FAILED, missing (identity) or not met."""
    if rule["held"] is True:
        return "held"
    if rule["held"] is None:
        return "not met"
    return "FAILED" if rule["id"] in MEASURABLE_RULES else "missing"


def verdict_line(acceptance: dict[str, Any]) -> str:
    """One line for the terminal: the verdict and the rules that did not hold."""
    bad = [r for r in acceptance["rules"] if r["held"] is not True]
    if not bad:
        return acceptance["verdict"]
    return acceptance["verdict"] + ": " + "; ".join(f"{r['id']}: {r['detail']}" for r in bad)


def verdict_report(cert: dict[str, Any]) -> list[str]:
    """What `station certify` and `station run` print of a certificate's verdict: the id,
    the verdict with its figure, one line per rule and, unless PASS, what did not hold."""
    acc = cert["acceptance"]
    lines = [f"certificate {cert['certificate_id']}: {acc['verdict']} (cross-validated RMSE "
             f"{acc['value_mm']:.4f} mm, threshold {acc['threshold_mm']:.4f} mm)"]
    for rule in acc["rules"]:
        lines.append(f"  {rule['id']:<11} {outcome_text(rule):<7} {shown_detail(rule)}")
        if rule["held"] is not True:
            lines.append(f"  {'':<11} -> {advice(rule)}")
    if acc["verdict"] != "PASS":
        lines.append(verdict_line(acc))
    return lines
