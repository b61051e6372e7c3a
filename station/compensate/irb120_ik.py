"""The former IRB 120-only inverse kinematics: now `station.compensate.ik`, which solves
every robot file of the family. Kept so that imports of the old name keep working."""

from station.compensate.ik import (
    N_CONFIGURATIONS,
    check_structure,
    confdata,
    inverse_kinematics,
    solve,
    within_limits,
)

__all__ = ["N_CONFIGURATIONS", "check_structure", "confdata", "inverse_kinematics", "solve",
           "within_limits"]
