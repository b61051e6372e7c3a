"""Why a parameter stayed at its nominal value: a cause, the parameters it depends on, and
the sentence CAL.json records for people.

Identification decides it (`station.identify.identifiability` for the numerical base set,
`station.identify.prior` for the parameters fixed by convention); front ends pick their
own wording from the cause and the partners, never by reading the sentence. A
calibration read back from CAL.json knows the sentence only (`HoldCause.RECORDED`).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass


class HoldCause(enum.StrEnum):
    """Why a parameter was held at nominal."""

    NO_EFFECT = "no_effect"  # it moves no cable length at these poses
    COMBINATION = "combination"  # its effect is (nearly) a combination of `partners`
    CONVENTION = "convention"  # gauge-fixed: it trades exactly with another (the MAP fit)
    CORRECTION = "correction"  # a non-parametric correction (rbf) took its part
    RECORDED = "recorded"  # read from a file: only the sentence is known


@dataclass(frozen=True)
class Held:
    """One held parameter: the cause, the parameters it depends on (COMBINATION: the
    largest first, at most three), and for CONVENTION and RECORDED the sentence itself."""

    cause: HoldCause
    partners: tuple[str, ...] = ()
    text: str = ""

    @property
    def reason(self) -> str:
        """The sentence (CAL.json's parameters[].reason)."""
        if self.cause is HoldCause.NO_EFFECT:
            return "no effect on the cable length at these poses"
        if self.cause is HoldCause.COMBINATION:
            return ("not identifiable from these poses: its effect is (nearly) a combination "
                    "of " + ", ".join(self.partners))
        if self.cause is HoldCause.CORRECTION:
            return "compensated by the rbf correction, not identified"
        return self.text

    def __str__(self) -> str:
        return self.reason
