"""Robot definitions as data: one TOML file per robot model here (`<key>.toml`), the
dataclass and its loader in `station.robots.robot` (docs/robots.md: adding a robot).

Adding a 6-axis ABB arm with a spherical wrist is adding `<key>.toml` here (or passing a
path), not new code.
"""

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

__all__ = ["DEFAULT_PRIOR_SCALE", "ROBOTS_DIR", "LinkCapsule", "LinkMasses",
           "PlausibleCorrection", "PriorScaleHyperprior", "Robot", "Tolerances", "load_robot",
           "robot_keys"]
