"""Robot definitions as data: one TOML file per robot model here (`<key>.toml`), the
dataclass and its loader in `station.robots.robot` (docs/robots.md: adding a robot).

Adding a 6-axis ABB arm with a spherical wrist is adding `<key>.toml` here (or passing a
path), not new code.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.lazy_face import lazy_face

if TYPE_CHECKING:
    from station.robots.robot import (
        DEFAULT_PRIOR_SCALE,
        ROBOTS_DIR,
        LinkCapsule,
        LinkMasses,
        PlausibleCorrection,
        PriorScaleHyperprior,
        Robot,
        Tolerances,
        load_robot,
        robot_keys,
    )

_EXPORTS = {
    "DEFAULT_PRIOR_SCALE": "robot",
    "ROBOTS_DIR": "robot",
    "LinkCapsule": "robot",
    "LinkMasses": "robot",
    "PlausibleCorrection": "robot",
    "PriorScaleHyperprior": "robot",
    "Robot": "robot",
    "Tolerances": "robot",
    "load_robot": "robot",
    "robot_keys": "robot",
}

__all__ = ["DEFAULT_PRIOR_SCALE", "ROBOTS_DIR", "LinkCapsule", "LinkMasses",
           "PlausibleCorrection", "PriorScaleHyperprior", "Robot", "Tolerances", "load_robot",
           "robot_keys"]

__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
