"""mbpoll (Debian's, on libmodbus) against the fake indicator: a read of the float, an
unmapped register (exception 02, "Illegal data address"), and writes to the read-only
value with FC06 and FC16 (exception 02, Modbus Application Protocol V1.1b3, 6.6, 6.12, 7).
"""

from __future__ import annotations

import shutil
import subprocess

import pytest

from drivers.indicator.fake import FakeIndicator
from drivers.indicator.registermap import GENERIC_FLOAT32 as MAP
from tests.system.conformance.conftest import LENGTH_MM

pytestmark = [pytest.mark.system,
              pytest.mark.skipif(shutil.which("mbpoll") is None,
                                 reason="mbpoll not installed (make system-deps)")]


def _mbpoll(fake: FakeIndicator, *options: str, write: tuple[str, ...] = ()
            ) -> subprocess.CompletedProcess[str]:
    """One mbpoll transaction (RTU 115200 8N1, 0-based references, 1 s timeout); `write`:
    the values to write (one: FC06, several: FC16)."""
    line = ["mbpoll", "-m", "rtu", "-a", str(MAP.unit), "-b", str(MAP.baudrate), "-P", "none",
            "-d", "8", "-s", "1", "-1", "-o", "1", "-0", *options, fake.device_path, *write]
    return subprocess.run(line, capture_output=True, text=True, timeout=20)


def test_reads_the_length(indicator: FakeIndicator) -> None:
    done = _mbpoll(indicator, "-t", "4:float", "-B", "-r", "0", "-c", "1")
    assert done.returncode == 0, done.stderr
    assert f"[0]: \t{LENGTH_MM:g}" in done.stdout


def test_an_unmapped_register_is_illegal_data_address(indicator: FakeIndicator) -> None:
    done = _mbpoll(indicator, "-t", "4", "-r", "100", "-c", "1")
    assert done.returncode != 0 and "Illegal data address" in done.stderr


@pytest.mark.parametrize("values", [("5",), ("5", "6")], ids=["fc06", "fc16"])
def test_a_write_to_the_read_only_value_is_illegal_data_address(
        indicator: FakeIndicator, values: tuple[str, ...]) -> None:
    done = _mbpoll(indicator, "-t", "4", "-r", "0", write=values)
    assert done.returncode != 0 and "Illegal data address" in done.stderr
    again = _mbpoll(indicator, "-t", "4:float", "-B", "-r", "0", "-c", "1")
    assert f"[0]: \t{LENGTH_MM:g}" in again.stdout  # nothing was written
