"""Modbus RTU client for the drawstring indicator: pymodbus frames over a pyserial port.

pymodbus builds and decodes the frames (`rtu.py`); this module owns the transaction because
the station must tell faults apart and count them: each request waits for exactly the
reply length it expects, so a reply with a bad CRC, an exception reply and no reply are
seen as such, logged (logger "drivers.indicator") and retried -- never returned as a value.
When the retries are used up, a `drivers.errors` exception with a one-line message naming
the port and the problem is raised.

Late replies: RTU frames carry no transaction id, so a reply that arrives after `timeout_s`
could be taken for the reply to a later request. After a timeout the client therefore
drains the line until it has been quiet for `drain_s` before it sends again, and once the
call has succeeded it drains again for `drain_s`, so that a late reply to an earlier try
of the same call is not taken for the next call's reply. A reply later than that can still
be mistaken, which no Modbus RTU master can rule out; keep `timeout_s` well above the
device's worst reply time.
"""

from __future__ import annotations

import logging
import threading
import time
from dataclasses import asdict, dataclass

import serial

from drivers import loopback
from drivers.errors import DeviceError, DeviceTimeout, ProtocolError
from drivers.indicator import rtu
from drivers.indicator.registermap import RegisterMap, RegisterMapError

log = logging.getLogger("drivers.indicator")

TIMEOUT_SLACK = 0.05  # of timeout_s: how late a wait for a reply may end past its deadline
SPIN_S = 0.0005  # a silent interval shorter than this is waited out without sleeping


class ModbusExceptionError(ProtocolError):
    """The indicator answered with a Modbus exception reply."""

    def __init__(self, message: str, code: int) -> None:
        super().__init__(message)
        self.code = code


@dataclass
class ClientStats:
    """Fault counters of one client (cumulative since it was made)."""

    reads: int = 0  # values returned
    requests: int = 0  # frames sent (first tries and retries)
    retries: int = 0  # frames sent again after a fault
    crc_errors: int = 0  # replies with a bad CRC or a garbled header
    timeouts: int = 0  # no (complete) reply within timeout_s
    exceptions: int = 0  # Modbus exception replies
    failures: int = 0  # calls that raised after the retries
    late_bytes: int = 0  # bytes drained from the line after a fault

    @property
    def faults(self) -> int:
        return self.crc_errors + self.timeouts + self.exceptions

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


@dataclass(frozen=True)
class TimedReading:
    """One length reading with the instants of its exchange (time.monotonic(), s): when
    its request's first byte was handed to the port, and when its reply's last byte was
    in. The device measured somewhere between the request's arrival and its reply's
    start: `request_s` plus the request's wire time, `reply_s` less the reply's
    (`IndicatorClient.wire_s`)."""

    request_s: float
    reply_s: float
    length_mm: float


class _AttemptFault(Exception):
    """One try went wrong; `kind` is the ClientStats counter it adds to."""

    def __init__(self, kind: str, text: str, code: int | None = None) -> None:
        super().__init__(text)
        self.kind = kind
        self.text = text
        self.code = code


def inter_frame_gap_s(
    baudrate: int, bytesize: int = 8, parity: str = "N", stopbits: int = 1
) -> float:
    """Modbus RTU silent interval: 3.5 characters, fixed at 1.75 ms above 19200 baud."""
    if baudrate > 19200:
        return 0.00175
    bits = 1 + bytesize + (0 if parity == "N" else 1) + stopbits
    return 3.5 * bits / baudrate


class IndicatorClient:
    """Reads the cable length from a Modbus RTU indicator on a serial port.

    `port` is a device path (/dev/ttyUSB0, /dev/pts/N) or any pyserial URL. The serial
    settings, unit, registers and value encoding come from `register_map`. Thread-safe:
    one transaction at a time.
    """

    def __init__(
        self,
        port: str,
        register_map: RegisterMap,
        timeout_s: float = 0.5,
        retries: int = 3,
        *,
        drain_s: float | None = None,
        inter_frame_s: float | None = None,
    ) -> None:
        if timeout_s <= 0:
            raise ValueError(f"timeout_s={timeout_s!r} must be > 0")
        if retries < 0:
            raise ValueError(f"retries={retries!r} must be >= 0")
        self.port = port
        self.register_map = register_map
        self.timeout_s = float(timeout_s)
        self.retries = int(retries)
        self.drain_s = self.timeout_s / 2 if drain_s is None else float(drain_s)
        m = register_map
        self.inter_frame_s = (
            inter_frame_gap_s(m.baudrate, m.bytesize, m.parity, m.stopbits)
            if inter_frame_s is None
            else float(inter_frame_s)
        )
        self.stats = ClientStats()
        self.decimals = 0
        self._serial: serial.Serial | None = None
        self._lock = threading.RLock()
        self._last_io = 0.0
        self._read_frame = rtu.read_request(m.unit, m.function, m.register, m.register_count)

    # -- connection -----------------------------------------------------------------------

    @property
    def connected(self) -> bool:
        return self._serial is not None

    def connect(self) -> IndicatorClient:
        """Open the port and, if the map has a decimal-point register, read it."""
        with self._lock:
            if self._serial is None:
                m = self.register_map
                try:
                    self._serial = serial.serial_for_url(
                        self.port,
                        baudrate=m.baudrate,
                        bytesize=m.bytesize,
                        parity=m.parity,
                        stopbits=m.stopbits,
                        timeout=self.timeout_s,
                        write_timeout=max(self.timeout_s, 1.0),
                        exclusive=True,
                    )
                except (serial.SerialException, OSError, ValueError) as exc:
                    reason = getattr(exc, "strerror", None) or str(exc)
                    raise DeviceError(f"{self.port}: cannot open serial port: {reason}") from None
                self._last_io = 0.0
                log.info("%s: opened (%s)", self.port, self.describe())
            if self.register_map.decimal_register is not None:
                self.refresh_decimals()
        return self

    def close(self) -> None:
        with self._lock:
            if self._serial is not None:
                try:
                    self._serial.close()
                finally:
                    self._serial = None
                    log.info("%s: closed", self.port)

    def __enter__(self) -> IndicatorClient:
        return self.connect()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def describe(self) -> str:
        """One line: serial settings and where the value is read."""
        m = self.register_map
        return (
            f"{m.baudrate} {m.bytesize}{m.parity}{m.stopbits}, unit {m.unit}, "
            f"function {m.function:02d}, register {m.register}, {m.data_type} "
            f"{m.word_order}-word"
        )

    # -- public reads ---------------------------------------------------------------------

    def read_length_mm(self) -> float:
        """One length reading in mm."""
        return self._read_sample()[1]

    def read_timed(self) -> TimedReading:
        """One length reading with its request's and its reply's instants (`TimedReading`),
        for readings taken back to back in motion."""
        request_s, reply_s, length_mm = self._read_sample_timed()
        return TimedReading(request_s, reply_s, length_mm)

    def wire_s(self, frame_bytes: int) -> float:
        """A frame of `frame_bytes` on the wire at the map's serial settings, s."""
        m = self.register_map
        bits = 1 + m.bytesize + (0 if m.parity == "N" else 1) + m.stopbits
        return frame_bytes * bits / m.baudrate

    def read_wire_s(self) -> tuple[float, float]:
        """(request, reply) of a length read on the wire, s."""
        m = self.register_map
        return (self.wire_s(len(self._read_frame)),
                self.wire_s(rtu.reply_length(m.function, m.register_count)))

    def read_samples(self, n: int, interval_s: float = 0.0) -> list[tuple[float, float]]:
        """`n` readings as (time_s, length_mm); time_s is time.monotonic() at the middle of
        the successful request/reply. With `interval_s` > 0 the requests are started on a
        fixed grid (t0 + i * interval_s), so slow replies do not make the sampling drift.
        """
        if n < 0:
            raise ValueError(f"n={n!r} must be >= 0")
        samples: list[tuple[float, float]] = []
        t0 = time.monotonic()
        for i in range(n):
            if interval_s > 0 and i:
                pause = t0 + i * interval_s - time.monotonic()
                if pause > 0:
                    time.sleep(pause)
            samples.append(self._read_sample())
        return samples

    def read_registers(self, address: int, count: int, function: int | None = None) -> list[int]:
        """Raw registers (for probing and the decimal-point register)."""
        m = self.register_map
        function = m.function if function is None else function
        frame = rtu.read_request(m.unit, function, address, count)
        reply, _ = self._transact(frame, rtu.reply_length(function, count), function,
                                  f"read of {count} register(s) at {address}")
        registers = reply.registers
        if len(registers) != count:
            raise ProtocolError(
                f"{self.port}: reply holds {len(registers)} registers, asked for {count}"
            )
        return registers

    def refresh_decimals(self) -> int:
        """Read the decimal-point register again (the display precision may be changed)."""
        m = self.register_map
        if m.decimal_register is None:
            self.decimals = 0
            return 0
        (value,) = self.read_registers(m.decimal_register, 1)
        try:
            self.decimals = m.decimals_from_register(value)
        except RegisterMapError as exc:
            raise RegisterMapError(f"{self.port}: {exc}") from None
        return self.decimals

    def zero(self) -> None:
        """Zero / tare the indicator: write `zero_value` to `zero_register` (function 06)."""
        m = self.register_map
        if m.zero_register is None:
            raise RegisterMapError(f"register map {m.name!r} has no zero register")
        frame = rtu.write_register_request(m.unit, m.zero_register, m.zero_value)
        reply, _ = self._transact(frame, rtu.reply_length(6), 6,
                                  f"zero command (register {m.zero_register})")
        if reply.pdu.address != m.zero_register or list(reply.pdu.registers) != [m.zero_value]:
            raise ProtocolError(f"{self.port}: zero command echo does not match the request")

    # -- transaction ----------------------------------------------------------------------

    def _read_sample(self) -> tuple[float, float]:
        request_s, reply_s, length_mm = self._read_sample_timed()
        return (request_s + reply_s) / 2, length_mm

    def _read_sample_timed(self) -> tuple[float, float, float]:
        m = self.register_map
        if not self.connected:
            self.connect()
        reply_len = rtu.reply_length(m.function, m.register_count)
        what = f"length read (function {m.function:02d}, register {m.register})"
        reply, (request_s, reply_s) = self._transact(self._read_frame, reply_len, m.function,
                                                     what)
        registers = reply.registers
        if len(registers) != m.register_count:
            self.stats.failures += 1
            raise ProtocolError(
                f"{self.port}: reply holds {len(registers)} registers, expected {m.register_count}"
            )
        length_mm = m.decode(registers, self.decimals)
        self.stats.reads += 1
        return request_s, reply_s, length_mm

    def _transact(
        self, frame: bytes, reply_len: int, function: int, what: str
    ) -> tuple[rtu.Reply, tuple[float, float]]:
        """Send `frame`, return the decoded reply and the (request, reply) instants of the
        try that succeeded; retry on faults."""
        with self._lock:
            if self._serial is None:
                self.connect()
            attempts = self.retries + 1
            last: _AttemptFault | None = None
            timed_out = False
            for attempt in range(1, attempts + 1):
                if attempt > 1:
                    self.stats.retries += 1
                try:
                    result = self._attempt(frame, reply_len, function)
                except _AttemptFault as fault:
                    last = fault
                    timed_out = timed_out or fault.kind == "timeouts"
                    setattr(self.stats, fault.kind, getattr(self.stats, fault.kind) + 1)
                    log.warning("%s: %s: %s (attempt %d of %d)", self.port, what, fault.text,
                                attempt, attempts)
                    if fault.kind == "exceptions" and fault.code in rtu.PERMANENT_EXCEPTIONS:
                        break  # the request itself is wrong: sending it again cannot help
                    self._drain(self.drain_s if fault.kind == "timeouts" else
                                max(3 * self.inter_frame_s, 0.005))
                    continue
                if timed_out:
                    # The reply to a timed-out try may still come after this one: swallow it
                    # now, so that it cannot be taken for the reply to the next call.
                    self._drain(self.drain_s)
                return result
            assert last is not None
            self.stats.failures += 1
            tries = f"after {attempt} attempt{'s' if attempt > 1 else ''}"
            message = f"{self.port}: {what}: {last.text} {tries}"
            log.error("%s", message)
            if last.kind == "timeouts":
                loopback.raise_if_failed(self.port)  # a fake that broke: say so, not wiring
                raise DeviceTimeout(f"{message} (check cable, power, serial settings, unit id)")
            if last.kind == "exceptions":
                hint = " (check the register map)" if last.code in rtu.PERMANENT_EXCEPTIONS else ""
                raise ModbusExceptionError(message + hint, code=last.code or 0)
            raise ProtocolError(message)

    def _attempt(self, frame: bytes, reply_len: int, function: int
                 ) -> tuple[rtu.Reply, tuple[float, float]]:
        ser = self._serial
        assert ser is not None
        self._wait_for_silence()
        try:
            if ser.in_waiting:
                stale = ser.read(ser.in_waiting)
                self.stats.late_bytes += len(stale)
                log.warning("%s: discarded %d stale byte(s) before sending: %s", self.port,
                            len(stale), rtu.hexstr(stale))
            t_sent = time.monotonic()  # the request's instant: nothing between it and write
            ser.write(frame)
            self.stats.requests += 1
            deadline = t_sent + self.timeout_s
            head = self._read_until(2, deadline)
            expected = self.register_map.unit
            if len(head) == 2 and head[0] == expected and head[1] == (function | 0x80):
                total = rtu.EXCEPTION_REPLY_LENGTH
            elif len(head) == 2 and head[0] == expected and head[1] == function:
                total = reply_len
            elif len(head) == 2:
                self._last_io = time.monotonic()
                raise _AttemptFault("crc_errors",
                                    f"bad CRC: garbled reply header {rtu.hexstr(head)}")
            else:
                total = reply_len
            data = head + self._read_until(total - len(head), deadline) if len(head) == 2 else head
            t_recv = time.monotonic()
            self._last_io = t_recv
        except serial.SerialException as exc:
            self.close()
            raise DeviceError(f"{self.port}: serial port failed: {exc}") from None
        except OSError as exc:
            self.close()
            raise DeviceError(f"{self.port}: serial port failed: {exc.strerror or exc}") from None
        if not data:
            raise _AttemptFault("timeouts", f"no reply within {self.timeout_s:g} s")
        if len(data) < total:
            raise _AttemptFault("timeouts", f"incomplete reply ({len(data)} of {total} bytes): "
                                f"{rtu.hexstr(data)}")
        try:
            reply = rtu.decode_reply(data)
        except rtu.FrameError as exc:
            raise _AttemptFault("crc_errors", f"{exc} in reply {rtu.hexstr(data)}") from None
        if (code := reply.exception_code) is not None:
            raise _AttemptFault("exceptions", rtu.exception_text(code), code=code)
        return reply, (t_sent, t_recv)

    def _wait_for_silence(self) -> None:
        """Wait out the line's silent interval since the last byte (`inter_frame_s`). One
        shorter than `SPIN_S` is waited without sleeping: a sleep that short costs a
        wake-up, and a busy host makes a wake-up late by milliseconds."""
        until = self._last_io + self.inter_frame_s
        gap = until - time.monotonic()
        if gap <= 0:
            return
        if gap > SPIN_S:
            time.sleep(gap)
            return
        while time.monotonic() < until:
            pass

    def _read_until(self, n: int, deadline: float) -> bytes:
        """Up to `n` bytes, returning as soon as they are there or at the deadline. Bytes
        already waiting are read at once, and the port's timeout (a tcsetattr(3) each time
        it changes) is changed only when it would end the wait more than `TIMEOUT_SLACK`
        of `timeout_s` after the deadline, or before it."""
        ser = self._serial
        assert ser is not None
        data = b""
        while len(data) < n:
            if ser.in_waiting >= n - len(data):
                data += ser.read(n - len(data))
                break
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                break
            slack = TIMEOUT_SLACK * self.timeout_s  # the wait may end this much late
            if ser.timeout is None or not remaining <= ser.timeout <= remaining + slack:
                ser.timeout = remaining + slack / 2
            chunk = ser.read(n - len(data))
            if not chunk:
                break
            data += chunk
        return data

    def _drain(self, quiet_s: float) -> None:
        """Discard what arrives until the line has been quiet for `quiet_s` (capped at 1 s)."""
        ser = self._serial
        if ser is None or quiet_s <= 0:
            return
        stop = time.monotonic() + max(1.0, quiet_s)
        drained = b""
        try:
            while time.monotonic() < stop:
                ser.timeout = quiet_s
                chunk = ser.read(max(1, ser.in_waiting))
                if not chunk:
                    break
                drained += chunk
        except (serial.SerialException, OSError):
            return
        finally:
            if self._serial is not None:
                self._serial.timeout = self.timeout_s
        if drained:
            self.stats.late_bytes += len(drained)
            log.warning("%s: drained %d late byte(s): %s", self.port, len(drained),
                        rtu.hexstr(drained[:32]))
        self._last_io = time.monotonic()
