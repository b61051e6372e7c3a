"""The identification's vocabulary: enums and term choices parsed once at the door, the
settings' JSON round trip, the command line's refusals, typed warnings."""

from __future__ import annotations

import dataclasses

import pytest

from station.cli import build_parser
from station.commands.identify import request_from_args
from station.errors import StationError
from station.identify.settings import (
    AUTO,
    NO_TERMS,
    Approach,
    Loss,
    Method,
    Prior,
    PriorScale,
    Settings,
    TermChoice,
    prior_settings_from_json,
    settings_json,
)
from station.model.calibration_report import CalibrationReport, Finding, FindingKind


def test_words_become_enums_where_they_enter():
    s = Settings(method="lm", prior="none", loss="huber", prior_scale="fixed",
                 approach="fixed", terms=("exit", "compliance"))
    assert s.method is Method.LM and s.prior is Prior.NONE and s.loss is Loss.HUBER
    assert s.prior_scale is PriorScale.FIXED and s.approach is Approach.FIXED
    assert s.terms == TermChoice(auto=False, families=("compliance", "exit"))  # canonical
    assert Settings().terms is AUTO and Settings(terms=()).terms == NO_TERMS


@pytest.mark.parametrize(("field", "value", "says"), [
    ("method", "gauss", "unknown method 'gauss' (choose ekf, bas"),
    ("prior", "flat", "unknown prior 'flat' (choose tolerance, none)"),
    ("loss", "cauchy", "unknown loss 'cauchy' (choose linear, huber, tukey)"),
    ("prior_scale", "cv", "unknown prior scale 'cv' (choose evidence, fixed)"),
    ("approach", "below", "unknown approach 'below'"),
    ("terms", ("gravity",), "unknown term family 'gravity'"),
])
def test_a_word_no_setting_takes_is_refused_at_once(field, value, says):
    with pytest.raises(StationError, match=says.replace("(", r"\(").replace(")", r"\)")):
        Settings(**{field: value})


def test_method_properties_replace_the_tables():
    assert Method.RBF.is_correction and not Method.UKF_SLM.is_correction
    assert Method.LM.gauss_newton_stage is Method.LM
    assert Method.PSO.gauss_newton_stage is Method.SLM
    assert Method.UKF_SLM.refined_by is Method.SLM and Method.BAS.refined_by is Method.BAS
    assert Method.UKF_SLM.warm_cv_stage is Method.SLM and Method.DE.warm_cv_stage is None


@pytest.mark.parametrize(("text", "choice"), [
    ("auto", AUTO), ("none", NO_TERMS), (" Exit , compliance", TermChoice(False, (
        "compliance", "exit"))),
])
def test_terms_are_parsed_once(text, choice):
    assert TermChoice.parse(text) == choice


@pytest.mark.parametrize(("text", "says"), [
    ("", "give auto, none, or a list"),
    (",", "give auto, none, or a list"),
    ("backlash,", "an empty name in the list"),
    ("auto,none", "auto and none cannot be combined with families"),
    ("backlash,auto", "auto and none cannot be combined with families"),
    ("gravity", "unknown term family 'gravity'"),
])
def test_bad_terms_are_one_line(text, says):
    with pytest.raises(StationError, match=says) as caught:
        TermChoice.parse(text)
    assert "\n" not in str(caught.value)


def test_the_settings_json_round_trip():
    s = Settings(method="slm", prior="tolerance", loss="linear", terms=("backlash",),
                 prior_scale="fixed", approach="fixed", length_sigma_mm=0.2)
    doc = settings_json(s)
    assert doc["terms"] == ["backlash"] and doc["loss"] == "linear"
    assert all(type(doc[k]) is str for k in ("method", "loss", "prior", "prior_scale",
                                              "approach"))
    back = Settings(method=doc["method"], **prior_settings_from_json(doc))
    assert back == dataclasses.replace(s, model="joints")
    # a record from before the prior, the robust fit and the terms
    old = prior_settings_from_json({})
    assert (old["prior"], old["loss"], old["terms"], old["prior_scale"]) == (
        Prior.NONE, Loss.LINEAR, NO_TERMS, PriorScale.FIXED)


def _request(*options: str):
    args = build_parser().parse_args(["identify", "data.csv", *options, "--out", "x.json"])
    return request_from_args(args)


def test_the_command_line_builds_one_settings():
    request = _request("--method", "lm", "--prior", "none", "--terms", "none", "--cv", "3")
    assert request.fit.method is Method.LM and request.fit.prior is Prior.NONE
    assert request.fit.terms == NO_TERMS and request.cv_folds == 3
    assert request.fit.prior_scale is PriorScale.EVIDENCE


@pytest.mark.parametrize(("options", "says"), [
    (("--terms", ""), "--terms: give auto, none"),
    (("--terms", ","), "--terms: give auto, none"),
    (("--terms", "auto,none"), "auto and none cannot be combined with families"),
    (("--prior", "none", "--prior-scale", "fixed"), "the prior's scale needs a prior"),
    (("--prior", "none", "--prior-scale", "evidence"), "the prior's scale needs a prior"),
])
def test_the_command_line_refuses_in_one_line(options, says):
    with pytest.raises(StationError, match=says):
        _request(*options)


def test_recorded_warnings_get_their_kind_back():
    blocks = Finding.outlier_blocks([(3, 5)])
    kept = Finding.outliers_kept(3)
    doc = {"outlier_share": 0.025, "outlier_blocks": [[3, 5]], "outliers_kept": [3, 4, 5],
           "adequacy": {"message": "the model does not explain the data"},
           "warnings": [blocks.text, kept.text, "the model does not explain the data",
                        "something a newer station says"]}
    report = CalibrationReport.from_json(doc)
    assert [w.kind for w in report.warnings] == [
        FindingKind.OUTLIER_BLOCKS, FindingKind.OUTLIERS_KEPT, FindingKind.INADEQUATE,
        FindingKind.OTHER]
    assert report.to_json() == {k: doc[k] for k in ("outlier_share", "outlier_blocks",
                                                     "warnings", "outliers_kept", "adequacy")}
