"""The words a calibration records for its prior and its loss, as enums (`enum.StrEnum`:
the value is the word in CAL.json). They sit in the model, below the identification, so
the calibration's reader and report parse them too; `station.identify.settings` offers
them with the other settings' enums.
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
