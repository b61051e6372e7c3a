"""minimalmodbus 2.1 (a third-party Modbus RTU master) against the fake indicator.

It checks what the Modbus Application Protocol V1.1b3 asks of a reply: the function code,
the byte count, the CRC, and for FC06 that the reply echoes the request (section 6.6:
"The normal response is an echo of the request"). The measured value is read-only: a
write to it is exception 02, ILLEGAL DATA ADDRESS (sections 6.6, 6.12, 7).
"""

from __future__ import annotations

from collections.abc import Iterator

import pytest

from drivers.indicator.fake import FakeIndicator
from drivers.indicator.registermap import GENERIC_FLOAT32 as MAP
from tests.system.conformance.conftest import LENGTH_MM

minimalmodbus = pytest.importorskip("minimalmodbus")

pytestmark = pytest.mark.system


@pytest.fixture()
def master(indicator: FakeIndicator) -> Iterator[object]:
    inst = minimalmodbus.Instrument(indicator.device_path, MAP.unit)
    inst.serial.baudrate = MAP.baudrate
    inst.serial.timeout = 0.5
    inst.clear_buffers_before_each_transaction = True
    yield inst
    inst.serial.close()


@pytest.mark.parametrize("function", [3, 4])
def test_reads_the_length(master, function: int) -> None:
    assert master.read_float(MAP.register, functioncode=function) == LENGTH_MM


def test_an_unmapped_register_is_exception_02(master) -> None:
    with pytest.raises(minimalmodbus.IllegalRequestError):
        master.read_register(100)


def test_fc06_to_the_read_only_value_is_exception_02(master) -> None:
    with pytest.raises(minimalmodbus.IllegalRequestError):
        master.write_register(MAP.register, 5, functioncode=6)
    assert master.read_float(MAP.register) == LENGTH_MM  # nothing was written


def test_fc16_to_the_read_only_value_is_exception_02(master) -> None:
    with pytest.raises(minimalmodbus.IllegalRequestError):
        master.write_registers(MAP.register, [0x4000, 0x0000])
    assert master.read_float(MAP.register) == LENGTH_MM


def test_the_zero_command_is_echoed_and_tares(master) -> None:
    assert MAP.zero_register is not None
    master.write_register(MAP.zero_register, MAP.zero_value, functioncode=6)  # checks the echo
    assert master.read_float(MAP.register) == 0.0
