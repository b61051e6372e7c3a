"""The operator's job after the collection, as steps: identify, validate, certify,
compensate, then done (no widgets, no I/O).

Each step says what it needs and what it gives, whether it is done, and, when it is not
possible yet, why ("validation needs a calibration"). The screens show the steps as one
line (`station.tui.widgets.job_steps`), give each its key in the footer and refuse a key
whose step is not possible with that reason. What a step does is the run layer's (the
same `station.run` entry the CLI's command calls); this module only decides what is
offered when.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

STEP_NAMES = ("identify", "validate", "certify", "compensate")


@dataclass(frozen=True)
class Step:
    """One step of the job as the operator sees it."""

    name: str
    key: str  # the footer key that opens it
    title: str
    needs: str
    gives: str
    done: bool = False
    blocked: str = ""  # why it is not possible yet ("" when it is)
    note: str = ""  # what came of it, e.g. the certificate's verdict

    @property
    def possible(self) -> bool:
        return not self.blocked


def job_steps(state: Any, *, robot_ready: bool) -> list[Step]:
    """The steps for the TUI's `StationState` (robot_ready: the devices answer and the
    station can move the robot)."""
    has_session = state.session_path is not None
    has_cal = state.calibration is not None
    no_cal = "identify first (r on Identification)"
    validation = getattr(state, "validation", None)
    certificate = state.certificate
    verdict = certificate.verdict if certificate is not None else ""
    return [
        Step("identify", "r", "Identify",
             "a session with its poses",
             "the identified parameters (<session>.calibration.json)",
             done=has_cal,
             blocked="" if has_session else "identification needs a session: collect one, "
                     "or pick one with Setup's F3"),
        Step("validate", "v", "Validate",
             "the calibration and the robot (it moves unattended to fresh poses)",
             "the error at fresh poses, compensated and not (<session>.validation.json), "
             "the certificate's validation section",
             done=validation is not None,
             blocked=(f"validation needs a calibration: {no_cal}" if not has_cal else
                      "" if robot_ready else "validation moves the robot: connect the "
                      "devices on Setup (F2) with RAPID running"),
             note="" if validation is None else
             f"compensated {validation['compensated']['rmse_mm']:.4f} mm"),
        Step("certify", "c", "Certify",
             "the calibration; a validation for a PASS",
             "certificate.pdf and .json (<session>.certificate/), recorded in the history",
             done=certificate is not None,
             blocked="" if has_cal else f"the certificate needs a calibration: {no_cal}",
             note=verdict),
        Step("compensate", "k", "Compensate",
             "the calibration and targets (a TARGETS.csv, or the validation poses)",
             "compensated.csv and Compensated.mod (RAPID) for the robot's program",
             done=getattr(state, "compensation_dir", None) is not None,
             blocked="" if has_cal else f"compensation needs a calibration: {no_cal}"),
    ]


def step(steps: list[Step], name: str) -> Step:
    return next(s for s in steps if s.name == name)


def next_open_step(steps: list[Step]) -> Step | None:
    """The first step not done that is possible (None: all done, or none possible)."""
    return next((s for s in steps if not s.done and s.possible), None)


def job_done(steps: list[Step]) -> bool:
    """Done: identified, validated, a PASS certificate, compensated."""
    return all(s.done for s in steps) and step(steps, "certify").note == "PASS"
