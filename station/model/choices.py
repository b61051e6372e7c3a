"""The words a calibration records for its prior, its loss and the poses' approach, as
enums (`enum.StrEnum`: the value is the word in CAL.json), and the names of the cable
models and the term families. They sit in the model, below the identification and free of
numpy, so the calibration's reader, its report, the term families and the command line's
parser (`station --help`) take them from here; `station.identify.settings` offers them
with the other settings' enums.
"""

from __future__ import annotations

import enum


class ModelKind(enum.StrEnum):
    """The cable-length model (`station.model.measurement`): `joints`, the paper's, from
    the joint readout alone; `cartesian`, from the controller's flange positions."""

    JOINTS = "joints"
    CARTESIAN = "cartesian"


MODELS: tuple[ModelKind, ...] = tuple(ModelKind)
# The one default of every command and the TUI: the controller's positions are not rounded
# as the joint readout is, so the cartesian model reaches below the readout's floor. Data
# without controller positions (a CSV without x,y,z) can only be fitted by the joints model.
DEFAULT_MODEL = ModelKind.CARTESIAN
MODEL_HELP = ("cable-length model (default cartesian: from the controller's flange "
              "positions; data without them, a CSV without x,y,z, gets joints and the "
              "output says so)")


class FamilyName(enum.StrEnum):
    """A term family (`station.model.terms.families`); the order is a calibration's."""

    COMPLIANCE = "compliance"
    BACKLASH = "backlash"
    SCALE = "scale"
    EXIT = "exit"


FAMILY_ORDER: tuple[FamilyName, ...] = tuple(FamilyName)  # the term families, in order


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
