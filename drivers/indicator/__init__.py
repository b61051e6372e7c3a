"""Drawstring indicator over Modbus RTU: register maps, the client, and a pty-backed fake.

    from drivers.indicator import IndicatorClient, RegisterMap, FakeIndicator, FaultSpec

    register_map = RegisterMap.from_toml("fixtures/indicators/lumel-n31u.toml")
    with IndicatorClient("/dev/ttyUSB0", register_map) as client:
        length_mm = client.read_length_mm()

Every name is resolved on first use (PEP 562): using the client does not load the
pymodbus server the fake needs, and the face imports none of its modules, so a module of
the package may import a sibling through it (`from drivers.indicator import rtu`) without
a loop.
"""

from __future__ import annotations

import logging
from typing import TYPE_CHECKING

from drivers.lazy_face import lazy_face

# Faults are logged to "drivers.indicator"; the application decides where they go.
logging.getLogger("drivers.indicator").addHandler(logging.NullHandler())

if TYPE_CHECKING:
    from drivers.indicator.client import ClientStats, IndicatorClient, ModbusExceptionError
    from drivers.indicator.fake import FakeIndicator, FakeStats
    from drivers.indicator.faults import FaultSpec, FaultSpecError
    from drivers.indicator.registermap import GENERIC_FLOAT32, RegisterMap, RegisterMapError

_EXPORTS = {
    "ClientStats": "client",
    "IndicatorClient": "client",
    "ModbusExceptionError": "client",
    "FakeIndicator": "fake",
    "FakeStats": "fake",
    "FaultSpec": "faults",
    "FaultSpecError": "faults",
    "GENERIC_FLOAT32": "registermap",
    "RegisterMap": "registermap",
    "RegisterMapError": "registermap",
}

__all__ = [
    "GENERIC_FLOAT32",
    "ClientStats",
    "FakeIndicator",
    "FakeStats",
    "FaultSpec",
    "FaultSpecError",
    "IndicatorClient",
    "ModbusExceptionError",
    "RegisterMap",
    "RegisterMapError",
]


__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
