"""Robot calibration station: collect drawstring cable lengths at planned robot poses,
identify the robot's kinematic errors, and certify the result.

Layering: `station` uses `drivers` (wire protocols) through small protocols; `drivers`
never imports `station`. See docs/ and ../shared/DESIGN.md.
"""

__version__ = "0.1.0"
