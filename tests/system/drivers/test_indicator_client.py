"""IndicatorClient against FakeIndicator over a real pty: values, faults, retries, errors."""

from __future__ import annotations

import logging
import time
from pathlib import Path

import pytest

from drivers.errors import DeviceError, DeviceTimeout, ProtocolError
from drivers.indicator import (
    GENERIC_FLOAT32,
    FakeIndicator,
    FaultSpec,
    IndicatorClient,
    ModbusExceptionError,
    RegisterMap,
)

pytestmark = [pytest.mark.system, pytest.mark.timeout(60)]

MAPS = Path(__file__).resolve().parents[3] / "fixtures" / "indicators"
# A pty answers in well under a millisecond, but a loaded 2-core machine can stall a thread
# for tens of milliseconds: short enough to keep the suite fast, long enough not to flake.
FAST = {"timeout_s": 0.1, "drain_s": 0.03}


class Length:
    """A length the test sets and the fake serves."""

    def __init__(self, value_mm: float = 1000.0) -> None:
        self.value_mm = value_mm
        self.calls = 0

    def __call__(self) -> float:
        self.calls += 1
        return self.value_mm


@pytest.fixture
def length() -> Length:
    return Length()


@pytest.fixture
def fake(length: Length):
    with FakeIndicator(length, GENERIC_FLOAT32, seed=1) as fake:
        yield fake


def fault_records(caplog: pytest.LogCaptureFixture) -> list[logging.LogRecord]:
    return [r for r in caplog.records
            if r.name == "drivers.indicator" and r.levelno == logging.WARNING
            and "attempt" in r.getMessage()]


def test_reads_the_served_length(fake: FakeIndicator, length: Length) -> None:
    assert fake.device_path.startswith("/dev/pts/")
    with IndicatorClient(fake.device_path, GENERIC_FLOAT32, **FAST) as client:
        for value in (0.0, 812.25, 1234.5, -3.5):
            length.value_mm = value
            assert client.read_length_mm() == value
        assert client.stats.reads == 4
        assert client.stats.faults == 0
    assert fake.stats.requests == 4 and fake.stats.replies == 4


def test_read_samples_are_timestamped_and_spaced(fake: FakeIndicator, length: Length) -> None:
    length.value_mm = 500.5
    with IndicatorClient(fake.device_path, GENERIC_FLOAT32, **FAST) as client:
        before = time.monotonic()
        samples = client.read_samples(5, interval_s=0.02)
        after = time.monotonic()
    assert [v for _, v in samples] == [500.5] * 5
    times = [t for t, _ in samples]
    assert before <= times[0] and times[-1] <= after
    assert all(b > a for a, b in zip(times, times[1:], strict=False))
    assert times[-1] - times[0] >= 4 * 0.02 * 0.9  # the grid is honoured (lower bound only)


@pytest.mark.parametrize(
    ("map_name", "decimals", "value_mm"),
    [("lumel-n31u", 0, 1234.5), ("novus-n1540", 1, 1234.5), ("novus-n1540", 0, 987.0),
     ("generic-float32", 0, 1500.125)],
)
def test_shipped_maps_round_trip_over_the_pty(
    map_name: str, decimals: int, value_mm: float
) -> None:
    register_map = RegisterMap.from_toml(MAPS / f"{map_name}.toml")
    with FakeIndicator(lambda: value_mm, register_map, decimals=decimals) as fake, \
            IndicatorClient(fake.device_path, register_map, **FAST) as client:
        assert client.decimals == decimals
        assert client.read_length_mm() == value_mm


def test_input_registers_and_other_word_orders() -> None:
    register_map = GENERIC_FLOAT32.replace(function=4, word_order="little", unit=17,
                                           register=100, data_type="int32", scale=0.001)
    with FakeIndicator(lambda: 1234.567, register_map) as fake, \
            IndicatorClient(fake.device_path, register_map, **FAST) as client:
        assert client.read_length_mm() == pytest.approx(1234.567, abs=1e-9)


def test_acceptance_1000_reads_with_10_percent_faulty_replies(
    fake: FakeIndicator, length: Length, caplog: pytest.LogCaptureFixture
) -> None:
    """10 % of replies corrupted or dropped: every read returns the right value, every fault
    is counted and logged."""
    caplog.set_level(logging.WARNING, logger="drivers.indicator")
    fake.set_faults(FaultSpec.parse("crc=0.07,drop=0.03"))
    # Each drop costs timeout + 2 drains; the fake frames by length, not by line silence, so
    # the 1.75 ms RTU gap is skipped. Together this keeps 1000 reads to a few seconds.
    with IndicatorClient(fake.device_path, GENERIC_FLOAT32, retries=5, inter_frame_s=0,
                         timeout_s=0.06, drain_s=0.02) as client:
        for i in range(1000):
            expected = 100.0 + 0.25 * i  # exact in float32
            length.value_mm = expected
            assert client.read_length_mm() == expected, f"read {i}"
        stats = client.stats
    injected = fake.stats
    assert stats.reads == 1000 and stats.failures == 0
    assert 60 <= injected.faults <= 160, injected  # about 10 % of ~1100 replies
    assert injected.corrupted > 20 and injected.dropped > 20
    # each injected fault cost the client one try; a stalled machine can only add timeouts
    assert stats.faults >= injected.faults
    assert stats.retries == stats.faults
    assert stats.requests == 1000 + stats.retries
    if stats.late_bytes == 0:  # no reply was late: the kinds match one to one
        assert stats.crc_errors == injected.corrupted
        assert stats.timeouts == injected.dropped
    assert len(fault_records(caplog)) == stats.faults


def test_exception_replies_are_retried_never_values(
    fake: FakeIndicator, length: Length, caplog: pytest.LogCaptureFixture
) -> None:
    caplog.set_level(logging.WARNING, logger="drivers.indicator")
    fake.set_faults(FaultSpec(exception_probability=0.2, exception_code=6))
    with IndicatorClient(fake.device_path, GENERIC_FLOAT32, retries=6, **FAST) as client:
        for i in range(100):
            length.value_mm = float(i)
            assert client.read_length_mm() == float(i)
    assert fake.stats.exceptions > 5
    assert client.stats.exceptions == fake.stats.exceptions
    assert any("device busy" in r.getMessage() for r in fault_records(caplog))


def test_delayed_replies_within_the_timeout_are_fine(fake: FakeIndicator, length: Length) -> None:
    fake.set_faults(FaultSpec(delay_s=0.01))
    with IndicatorClient(fake.device_path, GENERIC_FLOAT32, timeout_s=0.5) as client:
        for value in (1.0, 2.0, 3.0):
            length.value_mm = value
            assert client.read_length_mm() == value
    assert fake.stats.delayed == 3
    assert client.stats.faults == 0


def test_replies_later_than_the_timeout_never_leak_into_the_next_read(
    fake: FakeIndicator, length: Length
) -> None:
    """A device slower than the timeout: the late reply belongs to the same call, and the
    next call still gets its own value, not the previous one."""
    fake.set_faults(FaultSpec(delay_s=0.15))
    with IndicatorClient(fake.device_path, GENERIC_FLOAT32, retries=4, **FAST) as client:
        for value in (10.0, 20.0, 30.0, 40.0):
            length.value_mm = value
            assert client.read_length_mm() == value
    assert client.stats.timeouts >= 4
    assert fake.stats.ignored_busy >= 1  # retries sent while the device was still busy


def test_give_up_after_retries_with_one_line_errors(fake: FakeIndicator) -> None:
    port = fake.device_path
    with IndicatorClient(port, GENERIC_FLOAT32, retries=2, **FAST) as client:
        fake.set_faults(FaultSpec(drop_count=3))
        with pytest.raises(DeviceTimeout) as timeout:
            client.read_length_mm()
        fake.set_faults(FaultSpec(crc_count=3))
        with pytest.raises(ProtocolError, match="bad CRC") as crc:
            client.read_length_mm()
        fake.set_faults(FaultSpec(exception_count=3, exception_code=4))
        with pytest.raises(ModbusExceptionError, match="device failure") as exc:
            client.read_length_mm()
        assert exc.value.code == 4
        fake.set_faults(FaultSpec(drop_count=2))  # two faults, three tries: succeeds
        assert client.read_length_mm() == 1000.0
        assert client.stats.failures == 3
        assert client.stats.faults >= 5 + 3 + 3
    for error in (timeout, crc, exc):
        text = str(error.value)
        assert text.startswith(f"{port}: ") and "\n" not in text
        assert "after 3 attempts" in text


def test_illegal_address_fails_fast_without_retries(fake: FakeIndicator) -> None:
    wrong = GENERIC_FLOAT32.replace(register=100)
    with IndicatorClient(fake.device_path, wrong, retries=5, **FAST) as client:
        with pytest.raises(ModbusExceptionError, match="illegal data address") as info:
            client.read_length_mm()
        assert info.value.code == 2
        assert "register map" in str(info.value)
        assert client.stats.requests == 1


def test_wrong_unit_id_gets_silence(fake: FakeIndicator) -> None:
    with IndicatorClient(fake.device_path, GENERIC_FLOAT32.replace(unit=9), retries=1,
                         **FAST) as client, pytest.raises(DeviceTimeout, match="no reply"):
        client.read_length_mm()
    assert fake.stats.ignored_bad == 2 and fake.stats.requests == 0


def test_unplug_and_replug_keep_the_device_path(fake: FakeIndicator, length: Length) -> None:
    path = fake.device_path
    with IndicatorClient(path, GENERIC_FLOAT32, retries=1, **FAST) as client:
        assert client.read_length_mm() == 1000.0
        fake.unplug()
        with pytest.raises(DeviceTimeout, match=path):
            client.read_length_mm()
        assert fake.stats.ignored_unplugged == 2
        fake.replug()
        length.value_mm = 1001.0
        assert fake.device_path == path
        assert client.read_length_mm() == 1001.0


def test_zero_command_tares_the_display(fake: FakeIndicator, length: Length) -> None:
    length.value_mm = 840.0
    with IndicatorClient(fake.device_path, GENERIC_FLOAT32, **FAST) as client:
        client.zero()
        assert client.read_length_mm() == 0.0
        length.value_mm = 845.5
        assert client.read_length_mm() == 5.5
    assert fake.tare_offset_mm == 840.0


def test_fault_sequence_is_reproducible_from_the_seed(length: Length) -> None:
    def run() -> tuple[int, int]:
        faults = FaultSpec(crc_probability=0.3, exception_probability=0.2)
        with FakeIndicator(length, GENERIC_FLOAT32, faults, seed=42) as fake, \
                IndicatorClient(fake.device_path, GENERIC_FLOAT32, retries=8, **FAST) as c:
            for _ in range(30):
                c.read_length_mm()
            return fake.stats.corrupted, fake.stats.exceptions, c.stats.requests

    assert run() == run()


def test_port_errors_are_device_errors(tmp_path: Path) -> None:
    missing = str(tmp_path / "ttyUSB9")
    with pytest.raises(DeviceError, match="cannot open serial port") as info:
        IndicatorClient(missing, GENERIC_FLOAT32).connect()
    assert str(info.value).startswith(missing) and "\n" not in str(info.value)


def test_stopped_fake_gives_an_error_not_a_hang(length: Length) -> None:
    fake = FakeIndicator(length, GENERIC_FLOAT32).start()
    client = IndicatorClient(fake.device_path, GENERIC_FLOAT32, retries=1, **FAST).connect()
    assert client.read_length_mm() == 1000.0
    fake.stop()
    with pytest.raises(DeviceError):
        client.read_length_mm()
    client.close()
    with pytest.raises(DeviceError, match="not started"):
        _ = fake.device_path
