"""The words a calibration records for its prior, its loss and the poses' approach, as
enums (`enum.StrEnum`: the value is the word in CAL.json). They sit in the model, below
the identification, so the calibration's reader, its report and the term families parse
them too; `station.identify.settings` offers them with the other settings' enums.
"""

from __future__ import annotations

import enum


class Prior(enum.StrEnum):
    """`tolerance`: MAP with the robot's tolerances; `none`: the paper's unregularised fit."""

    TOLERANCE = "tolerance"
    NONE = "none"


class Loss(enum.StrEnum):
    """The screening's loss (`station.identify.robust`); `linear`: the plain fit."""

    LINEAR = "linear"
    HUBER = "huber"
    TUKEY = "tukey"

    @property
    def is_robust(self) -> bool:
        return self is not Loss.LINEAR


class Approach(enum.StrEnum):
    """How the poses were approached (`station.model.terms.families.approach_signs`):
    `fixed`, every joint from below; `row order`, as the poses follow each other."""

    FIXED = "fixed"
    ROW_ORDER = "row order"
