"""The bounds of every size-like option, from what the cell and this machine can do.

A value outside its bound is exit 2 at once, before any file is written or any device
starts, in one line that names the bound and why it is there; NaN and infinity are
refused as "not a number" rather than as too large or too small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from station.errors import StationError


@dataclass(frozen=True)
class Bound:
    """Allowed values low..high (`open_low`: low itself excluded), in `unit`; `why` says
    where the bound comes from."""

    low: float
    high: float
    unit: str
    why: str
    open_low: bool = False

    def check(self, flag: str, value: float | int | None) -> float | int | None:
        """`value` (None passes: the option was not given); StationError outside."""
        if value is None:
            return None
        unit = f" {self.unit}" if self.unit else ""
        if isinstance(value, float) and not math.isfinite(value):
            raise StationError(f"{flag} {value}: not a number; give {self.describe()}")
        too_low = value <= self.low if self.open_low else value < self.low
        if too_low or value > self.high:
            raise StationError(f"{flag} {value:g}{unit}: must be {self.describe()} "
                               f"({self.why})")
        return value

    def describe(self) -> str:
        unit = f" {self.unit}" if self.unit else ""
        low = f"> {self.low:g}" if self.open_low else f"at least {self.low:g}"
        return f"{low} and at most {self.high:g}{unit}"


FLYING_S = Bound(0.0, 300.0, "s", "a longer path is minutes of planning for more waypoints "
                 "than a calibration needs; 60 s matches 120 stop-and-go poses",
                 open_low=True)
POSES = Bound(1, 500, "poses", "a stop-and-go collection of 500 poses is hours at the cell "
              "and its plan draws 4 candidates per pose")
VALIDATION_POSES = Bound(3, 500, "poses", "a validation needs at least 3 poses; 500 is "
                         "hours at the cell")
CHECK_POSES = Bound(3, 500, "poses", "a check needs at least 3 poses; 500 is hours at the cell")
TRUTH_POSES = Bound(1, 10000, "poses", "the virtual cell's truth check; more adds nothing")
CV_FOLDS = Bound(2, 50, "folds", "each fold is one more fit; 10 is the convention")
MAX_CABLE_SPEED_MM_S = Bound(0.0, 5000.0, "mm/s", "1 m drawstring sensors are rated for "
                             "1-5 m/s", open_low=True)
TARGET_MM = Bound(0.0, 100.0, "mm", "a predicted aligned 3D error", open_low=True)
POOL = Bound(1, 20000, "candidate poses", "the D-optimal exchange scores every candidate "
             "each round")
