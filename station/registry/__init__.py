"""The calibration registry: history, the current calibration per robot, drift checks.

    location = resolve(args.registry, config_url=cell.registry.url)   # location.py
    with Registry.open(location) as registry:                          # store.py
        registry.record(*certificate_record(...))                      # records.py
        registry.entries(robot_serial="120-1")
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.lazy_face import lazy_face

if TYPE_CHECKING:
    from station.registry.location import RegistryLocation, parse, resolve
    from station.registry.store import Registry

_EXPORTS = {
    "RegistryLocation": "location",
    "parse": "location",
    "resolve": "location",
    "Registry": "store",
}

__all__ = ["Registry", "RegistryLocation", "parse", "resolve"]

__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
