"""The term families of one calibration and what they need: a `TermSet`.

The full parameter vector of a calibration with terms is the 31 geometric entries
(`station.parameters`) followed by each family's parameters, in FAMILY_ORDER. A TermSet
names the families and carries their fixed inputs: the loads on the joints (the robot
file's link masses, the cell's payload and the cable's spring force), the anchor and
hook that point the cable's pull (the "before" fit's anchor, the configured hook), and
how the poses were approached (`fixed`: every joint from below; `row order`: as the
poses follow each other). CAL.json `terms` records it (`to_json` / `from_json`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from station.errors import StationError
from station.model.choices import Approach, FamilyName
from station.model.data import PoseData
from station.model.parameters import N_PARAMETERS
from station.model.terms import families as fam
from station.model.terms.statics import Loads
from station.robots import LinkMasses, Robot


@dataclass(frozen=True)
class TermSet:
    """Families (canonical order) and their inputs (module docstring)."""

    families: tuple[str, ...]
    loads: Loads
    anchor_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    hook_mm: tuple[float, float, float] = (0.0, 0.0, 0.0)
    approach: str = "fixed"

    def __post_init__(self) -> None:
        if tuple(f for f in fam.FAMILY_ORDER if f in self.families) != tuple(self.families):
            raise ValueError(f"term families must be distinct, in the order {fam.FAMILY_ORDER}")
        if self.approach not in fam.APPROACHES:
            raise ValueError(f"approach must be one of {fam.APPROACHES}")

    def with_families(self, families: tuple[str, ...]) -> TermSet:
        ordered = tuple(f for f in fam.FAMILY_ORDER if f in families)
        return TermSet(ordered, self.loads, self.anchor_mm, self.hook_mm, self.approach)

    # -- the parameter vector ---------------------------------------------------------
    @property
    def n_parameters(self) -> int:
        return sum(len(fam.FAMILIES[f].parameters) for f in self.families)

    def slice_of(self, family: str) -> slice:
        """The family's entries in the term vector (after the 31 geometric ones)."""
        start = 0
        for name in self.families:
            size = len(fam.FAMILIES[name].parameters)
            if name == family:
                return slice(start, start + size)
            start += size
        raise KeyError(family)

    @property
    def names(self) -> list[str]:
        return [p for f in self.families for p in fam.FAMILIES[f].parameters]

    @property
    def units(self) -> list[str]:
        return [fam.FAMILIES[f].unit for f in self.families for _ in fam.FAMILIES[f].parameters]

    @property
    def display_scale(self) -> np.ndarray:
        return np.array([fam.FAMILIES[f].display_scale for f in self.families
                         for _ in fam.FAMILIES[f].parameters], float)

    @property
    def family_of(self) -> list[str]:
        return [f for f in self.families for _ in fam.FAMILIES[f].parameters]

    def prior_sigma(self, robot: Robot) -> np.ndarray:
        parts = [fam.family_prior_sigma(f, robot) for f in self.families]
        return np.concatenate(parts) if parts else np.zeros(0)

    # -- what the model needs per pose -----------------------------------------------------
    def joint_basis(self, data: PoseData, robot: Robot) -> np.ndarray:
        """B (N, 6, T): the link angles are q + B t (zero columns for length families)."""
        basis = np.zeros((data.n_poses, 6, self.n_parameters))
        q_rad = np.radians(data.joints_deg)
        if FamilyName.COMPLIANCE in self.families:
            rates = (None if data.speed_deg_s is None or data.accel_deg_s2 is None
                     else (np.radians(data.speed_deg_s), np.radians(data.accel_deg_s2)))
            basis[:, :, self.slice_of(FamilyName.COMPLIANCE)] = fam.compliance_basis(
                q_rad, data.length_mm, robot, self.loads, np.asarray(self.hook_mm, float),
                np.asarray(self.anchor_mm, float), rates)
        if FamilyName.BACKLASH in self.families:
            signs = (data.approach if data.approach is not None
                     else fam.approach_signs(data.joints_deg, self.approach))
            basis[:, :, self.slice_of(FamilyName.BACKLASH)] = fam.backlash_basis(signs)
        return basis

    @property
    def has_joint_terms(self) -> bool:
        return any(fam.FAMILIES[f].kind is fam.FamilyKind.JOINT for f in self.families)

    def sensor_terms(self, values: np.ndarray) -> dict[str, Any]:
        """The length families' values in a full parameter vector: {"scale": s, "exit":
        [5] or None} (what a validation's expected length needs)."""
        values = np.asarray(values, float)
        scale = 0.0
        if FamilyName.SCALE in self.families:
            scale = float(values[N_PARAMETERS + self.slice_of(FamilyName.SCALE).start])
        exit_t = None
        if FamilyName.EXIT in self.families:
            inner = self.slice_of(FamilyName.EXIT)
            exit_t = [float(v) for v in values[N_PARAMETERS + inner.start:
                                               N_PARAMETERS + inner.stop]]
        return {"scale": scale, "exit": exit_t}

    # -- CAL.json -------------------------------------------------------------------------
    def to_json(self) -> dict[str, Any]:
        return {
            "families": list(self.families),
            "parameters": self.names,
            "loads": self.loads.to_json(),
            "cable_pull_anchor_mm": [float(v) for v in self.anchor_mm],
            "hook_mm": [float(v) for v in self.hook_mm],
            "approach": self.approach,
            "approach_note": ("every joint approached each pose from below (moving up): "
                              "compensated targets must be approached the same way")
            if Approach(self.approach) is Approach.FIXED else
            "the poses were approached as they follow each other; compensated targets "
            "assume every joint approaches from below (moving up)",
        }

    @classmethod
    def from_json(cls, doc: Any, robot: Robot, where: str) -> TermSet:
        try:
            loads = doc["loads"]
            masses = robot.masses if loads.get("link_masses_kg") is not None else None
            if masses is not None and len(loads["link_masses_kg"]) == 6:
                masses = LinkMasses(np.array(loads["link_masses_kg"], float), masses.com_mm,
                                    str(loads.get("link_masses_source", "")))
            return cls(
                families=tuple(str(f) for f in doc["families"]),
                loads=Loads(masses, float(loads["payload_kg"]),
                            tuple(float(v) for v in loads["payload_com_mm"]),  # type: ignore[arg-type]
                            tuple(float(v) for v in loads["cable_force_n"]),  # type: ignore[arg-type]
                            tuple(float(v) for v in loads["cable_range_mm"])),  # type: ignore[arg-type]
                anchor_mm=tuple(float(v) for v in doc["cable_pull_anchor_mm"]),  # type: ignore[arg-type]
                hook_mm=tuple(float(v) for v in doc["hook_mm"]),  # type: ignore[arg-type]
                approach=str(doc.get("approach", "fixed")),
            )
        except (KeyError, TypeError, ValueError) as exc:
            raise StationError(f"{where}: terms are malformed ({exc})") from None
