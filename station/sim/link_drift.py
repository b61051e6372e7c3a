r"""The virtual robot's drift: its link lengths change slowly, as a robot warming up does.

`drift=MM` in a faults spec (or `station check --sim --drift MM`): every link length with
a non-zero nominal value (d1, a2, a3, d4, d6 on the IRB 120) grows in proportion to its
length, as thermal expansion makes it, the longest by MM at the end:
    delta_i(k) = MM (L_i / L_max) w(k),
    w(k) = (1 - exp(-k / tau)) / (1 - exp(-K / tau)),  K = n_moves - 1, tau = K / 3,
the same saturating rise as the cable-zero creep (station.sim.reading_faults), over the
moves k of a run of n_moves poses (held at MM after the last). The controller's own
(nominal) model does not see it: only the cable length, through the true hook position.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from station.sim.truth import CellTruth

TAU_FRACTION = 1.0 / 3.0


class LinkDrift:
    """The drifted truth at each move of a run (see the module docstring)."""

    def __init__(self, truth: CellTruth, drift_mm: float, n_moves: int) -> None:
        self.truth = truth
        self.drift_mm = float(drift_mm)
        self.n_moves = max(int(n_moves), 1)
        layout = truth.layout
        is_length = np.array(layout.units[:24]) == "mm"
        nominal = np.abs(np.asarray(layout.nominal_dh[:24], float)) * is_length
        self.direction = nominal / nominal.max() if nominal.max() > 0 else nominal
        self._cache: dict[int, CellTruth] = {}

    @property
    def active(self) -> bool:
        return self.drift_mm != 0.0

    def weight(self, move: int) -> float:
        """w(k): 0 at the first move, 1 at the last (and after)."""
        last = self.n_moves - 1
        if move <= 0 or last <= 0:
            return 0.0 if move <= 0 and last > 0 else 1.0
        k = min(move, last)
        tau = TAU_FRACTION * last
        return (1.0 - math.exp(-k / tau)) / (1.0 - math.exp(-last / tau))

    def link_change_mm(self, move: int) -> np.ndarray:
        """(24,) change of the kinematic parameters at move k, mm (angles unchanged)."""
        return self.drift_mm * self.weight(move) * self.direction

    def truth_at(self, move: int) -> CellTruth:
        key = min(max(move, 0), self.n_moves - 1)
        if key not in self._cache:
            values = self.truth.values.copy()
            values[:24] += self.link_change_mm(key)
            self._cache[key] = dataclasses.replace(self.truth, values=values)
        return self._cache[key]

    def length_mm(self, joints_deg: np.ndarray, move: int) -> np.ndarray:
        return self.truth_at(move).length_mm(joints_deg)
