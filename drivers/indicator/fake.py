"""Fake drawstring indicator: a pymodbus RTU server behind a pseudo-terminal, with line faults.

The client opens `device_path` (/dev/pts/N) exactly as it opens a USB-RS485 adapter. Wiring::

    client --- pty A ---[ relay: framing, unit filter, faults, unplug ]--- pty B --- pymodbus
    (device_path)                                                        ModbusSerialServer

The pymodbus server owns the register model (`SimDevice`) and answers; its action callback
encodes `length_fn()` per the `RegisterMap` at the moment of each read. The one request a
collection sends back to back, the read of exactly the value's registers (function 03 or
04), the relay answers itself with the same frame (`_answer_value`), built by pymodbus
as the server builds it: two pty hops and the server's turn on the loop fewer, so that
the reply is ready within the line's time. pymodbus' server has
no hook to drop, delay or garble a reply without stalling its loop, so a small relay between
the two ptys does that on whole RTU frames. Everything on both ptys is real Modbus RTU.

The device model is a half-duplex RS485 slave: requests for another unit id, requests with
a bad CRC, and requests that arrive while a delayed reply is still pending get no answer.
`line_time_fn` gives each reply the time a real line takes (both frames at the baud rate
and the indicator's turnaround), counted from the request's arrival (`last_request_s`);
a pty alone answers in microseconds. With `line_process` the client's end of the pty is
held by a process of its own (`drivers.indicator.line`), which stamps each request's
arrival and writes each reply at its instant, however late this process gets to them:
the timing of a device on its own line, where the loop here shares its interpreter with
whatever else runs beside it (a virtual cell's controller and EGM stream).
Server and relay share one asyncio loop in a background thread. An exception inside that
loop (a bug, or a pymodbus release that changed under us) is recorded once in
`drivers.loopback` under the device path, and the fake stops answering: its client then
fails at once naming the exception, instead of timing out on a loop of tracebacks.
"""

from __future__ import annotations

import asyncio
import contextlib
import fcntl
import logging
import os
import random
import socket
import subprocess
import sys
import threading
import time
import tty
from collections import deque
from collections.abc import Callable
from dataclasses import asdict, dataclass

from pymodbus.constants import ExcCodes
from pymodbus.framer import FramerType
from pymodbus.server import ModbusSerialServer
from pymodbus.simulator import DataType, SimData, SimDevice

from drivers import loopback
from drivers.errors import DeviceError
from drivers.indicator import line, rtu
from drivers.indicator.faults import FaultSpec
from drivers.indicator.registermap import RegisterMap

log = logging.getLogger("drivers.indicator.fake")

LINE_START_S = 10.0  # the line process's start (an interpreter's) on a busy machine
LOOP_NICE = -10  # the loop thread's nice with a line process, where allowed (Linux: per thread)


@dataclass
class FakeStats:
    """What the fake saw and did (cumulative)."""

    requests: int = 0  # well-formed requests for our unit passed to the server
    replies: int = 0  # replies sent to the client (faulty ones included)
    dropped: int = 0  # replies withheld (drop fault)
    corrupted: int = 0  # replies sent with a garbled byte (crc fault)
    exceptions: int = 0  # exception replies injected (exception fault)
    delayed: int = 0  # replies sent late (delay fault)
    ignored_busy: int = 0  # requests ignored while a delayed reply was pending
    ignored_unplugged: int = 0  # requests ignored while unplugged
    ignored_bad: int = 0  # requests ignored: bad CRC, other unit id, undecodable

    @property
    def faults(self) -> int:
        return self.dropped + self.corrupted + self.exceptions

    def as_dict(self) -> dict[str, int]:
        return asdict(self)


def _open_pty() -> tuple[int, int, str]:
    master, slave = os.openpty()
    tty.setraw(slave)  # no echo, no line editing: bytes pass unchanged
    flags = fcntl.fcntl(master, fcntl.F_GETFL)
    fcntl.fcntl(master, fcntl.F_SETFL, flags | os.O_NONBLOCK)
    return master, slave, os.ttyname(slave)


class _Framer:
    """Splits a byte stream into RTU frames by their function code and byte count."""

    def __init__(self, *, requests: bool) -> None:
        self.requests = requests
        self.buffer = b""

    def feed(self, data: bytes) -> list[bytes]:
        """Complete frames so far; an unframeable buffer is returned whole."""
        self.buffer += data
        frames: list[bytes] = []
        while len(self.buffer) >= 2:
            size = rtu.frame_size(self.buffer, request=self.requests)
            if size is None:
                frames.append(self.buffer)
                self.buffer = b""
            elif size == 0 or len(self.buffer) < size:
                break
            else:
                frames.append(self.buffer[:size])
                self.buffer = self.buffer[size:]
        return frames


class FakeIndicator:
    """A Modbus RTU indicator on a pty that serves `length_fn()` (mm) per `register_map`."""

    def __init__(
        self,
        length_fn: Callable[[], float],
        register_map: RegisterMap,
        faults: FaultSpec | None = None,
        seed: int = 0,
        *,
        decimals: int = 0,
        record_wire: int = 0,
        line_time_fn: Callable[[], float] | None = None,
        line_process: bool = False,
    ) -> None:
        self.length_fn = length_fn
        # each read's time on an RS485 line from its request's arrival to its reply, s
        # (None: 0)
        self.line_time_fn = line_time_fn
        self.last_request_s: float | None = None  # monotonic time the last request arrived
        self.line_process = line_process
        self._line: subprocess.Popen[bytes] | None = None
        self._line_socket: socket.socket | None = None
        self._busy_until = 0.0  # with a line process: the last reply's end on the line
        self.register_map = register_map
        self.decimals = decimals
        if register_map.decimal_register is None and decimals:
            raise ValueError("decimals need a register map with a decimal_register")
        if register_map.decimal_register is not None:
            register_map.decimal_register_value(decimals)  # raises if the map cannot show it
        self.stats = FakeStats()
        self.tare_offset_mm = 0.0
        # (direction, frame) for direction "request" (client -> device) and "reply"
        self.wire: deque[tuple[str, bytes]] = deque(maxlen=record_wire or None)
        self._record = record_wire > 0
        self._faults = faults or FaultSpec()
        self._counts = self._counts_from(self._faults)
        self._rng = random.Random(seed)
        self._unplugged = False
        self._pending = 0  # delayed replies not yet sent
        self._lock = threading.Lock()
        self._thread: threading.Thread | None = None
        self._loop: asyncio.AbstractEventLoop | None = None
        self._server: ModbusSerialServer | None = None
        self._fds: list[int] = []
        self._master_a = self._master_b = -1
        self._device_path: str | None = None
        self._ready = threading.Event()
        self._startup_error: BaseException | None = None
        m = register_map
        self._value_requests = frozenset(rtu.read_request(m.unit, function, m.register,
                                                          m.register_count) for function in (3, 4))

    # -- lifecycle ------------------------------------------------------------------------

    @property
    def device_path(self) -> str:
        """The serial device the client opens (valid between start() and stop())."""
        if self._device_path is None:
            raise DeviceError("fake indicator is not started")
        return self._device_path

    @property
    def failure(self) -> str | None:
        """What broke the fake inside (one line), or None while it works."""
        return None if self._device_path is None else loopback.failure(self._device_path)

    @property
    def running(self) -> bool:
        return self._thread is not None and self._thread.is_alive()

    def start(self) -> FakeIndicator:
        if self.running:
            return self
        self._master_a, slave_a, self._device_path = _open_pty()
        self._master_b, slave_b, server_path = _open_pty()
        # Keep the slave ends open so the masters never see EIO while nobody else has them.
        self._fds = [self._master_a, slave_a, self._master_b, slave_b]
        if self.line_process:
            try:
                self._start_line()
            except BaseException:
                self.stop()
                raise
        self._ready.clear()
        self._startup_error = None
        self._thread = threading.Thread(
            target=self._run, args=(server_path,), name="fake-indicator", daemon=True
        )
        self._thread.start()
        if not self._ready.wait(10) or self._startup_error is not None:
            self.stop()
            raise DeviceError(f"fake indicator did not start: {self._startup_error}")
        log.info("fake indicator on %s (%s)", self._device_path, self.register_map.name)
        return self

    def _start_line(self) -> None:
        """Start the line process (`drivers.indicator.line`) on the client's end of the pty."""
        ours, theirs = socket.socketpair(socket.AF_UNIX, socket.SOCK_SEQPACKET)
        try:
            self._line = subprocess.Popen(
                [sys.executable, "-I", line.__file__, str(self._master_a), str(theirs.fileno())],
                pass_fds=(self._master_a, theirs.fileno()), close_fds=True,
                stdin=subprocess.DEVNULL)
        except OSError:
            ours.close()
            raise
        finally:
            theirs.close()
        self._line_socket = ours
        ours.settimeout(LINE_START_S)
        try:
            up = ours.recv(line.MAX_MESSAGE)
        except OSError:
            up = b""
        ours.settimeout(None)
        if up != line.UP:
            self._stop_line()
            raise DeviceError("the fake indicator's line process did not start")

    def _stop_line(self) -> None:
        sock, proc = self._line_socket, self._line
        self._line_socket = self._line = None
        if sock is not None:
            sock.close()  # the line process ends when its socket closes
        if proc is not None:
            try:
                proc.wait(2)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()

    def stop(self) -> None:
        loop, thread = self._loop, self._thread
        if loop is not None and thread is not None and thread.is_alive():
            with contextlib.suppress(RuntimeError):
                asyncio.run_coroutine_threadsafe(self._shutdown(), loop).result(5)
            thread.join(5)
        self._thread = None
        self._loop = None
        self._stop_line()
        for fd in self._fds:
            with contextlib.suppress(OSError):
                os.close(fd)
        self._fds = []
        if self._device_path is not None:
            loopback.clear(self._device_path)
        self._device_path = None

    def __enter__(self) -> FakeIndicator:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- controls -------------------------------------------------------------------------

    @property
    def faults(self) -> FaultSpec:
        return self._faults

    def set_faults(self, faults: FaultSpec | None) -> None:
        """Replace the fault spec (its counts start again)."""
        with self._lock:
            self._faults = faults or FaultSpec()
            self._counts = self._counts_from(self._faults)

    def unplug(self) -> None:
        """Stop answering entirely (as a pulled cable); the device path stays."""
        with self._lock:
            self._unplugged = True
        log.info("fake indicator %s unplugged", self._device_path)

    def replug(self) -> None:
        """Answer again."""
        with self._lock:
            self._unplugged = False
        log.info("fake indicator %s replugged", self._device_path)

    @property
    def unplugged(self) -> bool:
        return self._unplugged

    # -- the thread -----------------------------------------------------------------------

    def _run(self, server_path: str) -> None:
        if self.line_process:  # a device's replies wait for no other thread of the process
            with contextlib.suppress(AttributeError, OSError):
                os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), LOOP_NICE)
        loop = asyncio.new_event_loop()
        loop.set_exception_handler(self._on_loop_error)
        self._loop = loop
        try:
            loop.run_until_complete(self._startup(server_path))
        except BaseException as exc:  # reported to start()
            self._startup_error = exc
            self._ready.set()
            loop.close()
            return
        self._ready.set()
        try:
            loop.run_forever()
        finally:
            loop.close()

    async def _startup(self, server_path: str) -> None:
        m = self.register_map
        self._server = ModbusSerialServer(
            self._device_model(),
            framer=FramerType.RTU,
            port=server_path,
            baudrate=m.baudrate,
            bytesize=m.bytesize,
            parity=m.parity,
            stopbits=m.stopbits,
            reconnect_delay=0,
        )
        await self._server.serve_forever(background=True)
        loop = asyncio.get_running_loop()
        self._from_client = _Framer(requests=True)
        self._from_server = _Framer(requests=False)
        if self._line_socket is not None:
            loop.add_reader(self._line_socket.fileno(), self._guarded, self._on_line_message)
        else:
            loop.add_reader(self._master_a, self._guarded, self._on_client_bytes)
        loop.add_reader(self._master_b, self._guarded, self._on_server_bytes)

    async def _shutdown(self) -> None:
        loop = asyncio.get_running_loop()
        for fd in self._reader_fds():
            with contextlib.suppress(Exception):
                loop.remove_reader(fd)
        if self._server is not None:
            with contextlib.suppress(Exception):
                await self._server.shutdown()
        loop.call_soon(loop.stop)

    # -- failures inside the loop ---------------------------------------------------------

    def _guarded(self, callback: Callable[[], None]) -> None:
        try:
            callback()
        except Exception as exc:
            self._fail(exc)

    def _on_loop_error(self, loop: asyncio.AbstractEventLoop, context: dict) -> None:
        exc = context.get("exception")
        self._fail(exc if isinstance(exc, BaseException) else RuntimeError(context["message"]))

    def _fail(self, exc: BaseException) -> None:
        """Record the first failure and stop answering (module docstring)."""
        if self._device_path is None:
            return
        loopback.record_failure(
            self._device_path, f"fake indicator ({loopback.library_version('pymodbus')})", exc)
        loop = self._loop
        if loop is not None:
            for fd in self._reader_fds():
                with contextlib.suppress(Exception):
                    loop.remove_reader(fd)

    def _reader_fds(self) -> list[int]:
        client = self._master_a if self._line_socket is None else self._line_socket.fileno()
        return [client, self._master_b]

    # -- device model (runs in the server) ------------------------------------------------

    def _device_model(self) -> SimDevice:
        m = self.register_map
        regs = DataType.REGISTERS
        blocks = [SimData(m.register, count=m.register_count, values=0, datatype=regs)]
        if m.decimal_register is not None:
            dp_value = m.decimal_register_value(self.decimals)
            blocks.append(SimData(m.decimal_register, values=dp_value, datatype=regs))
        if m.zero_register is not None:
            blocks.append(SimData(m.zero_register, values=0, datatype=DataType.REGISTERS))
        value_range = range(m.register, m.register + m.register_count)
        for block in blocks[1:]:
            if block.address in value_range:
                raise ValueError(f"register map {m.name!r}: registers overlap the value")

        async def action(function_code: int, start_address: int, address: int, count: int,
                         registers: list[int], set_values: list[int] | list[bool] | None
                         ) -> ExcCodes | None:
            if set_values is not None:
                # Only the zero command's register takes a write: the measured value and the
                # decimal point are read-only. Modbus Application Protocol V1.1b3, 6.6 (FC06)
                # and 6.12 (FC16): a register address the device does not accept is
                # exception 02, ILLEGAL DATA ADDRESS (section 7), and nothing is written.
                if not m.writable(address, count):
                    return ExcCodes.ILLEGAL_ADDRESS
                if (m.zero_register is not None and address <= m.zero_register < address + count
                        and set_values[m.zero_register - address] == m.zero_value):
                    try:
                        self.tare_offset_mm = float(self.length_fn())  # display reads 0 now
                    except Exception:
                        log.exception("fake indicator: length_fn failed")
                        return ExcCodes.DEVICE_FAILURE
                return None
            if address < value_range.stop and value_range.start < address + count:
                try:
                    length_mm = float(self.length_fn()) - self.tare_offset_mm
                except Exception:
                    log.exception("fake indicator: length_fn failed")
                    return ExcCodes.DEVICE_FAILURE
                offset = m.register - start_address
                registers[offset : offset + m.register_count] = m.encode(length_mm, self.decimals)
            return None

        # Shared register block: function 03 and 04 read the same registers, as on many
        # indicators; addresses the map does not define answer "illegal data address".
        return SimDevice(id=m.unit, simdata=sorted(blocks, key=lambda b: b.address), action=action)

    # -- relay (runs in the loop) ---------------------------------------------------------

    def _on_client_bytes(self) -> None:
        arrived = time.monotonic()
        try:
            data = os.read(self._master_a, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            return
        self._on_arrival(arrived, data)

    def _on_line_message(self) -> None:
        """Bytes the line process read from the client, with their arrival (module doc)."""
        assert self._line_socket is not None
        try:
            message = self._line_socket.recv(line.MAX_MESSAGE)
        except (BlockingIOError, InterruptedError):
            return
        if not message:
            raise RuntimeError("the fake indicator's line process ended")
        if message[:1] == line.ARRIVED:
            (arrived,) = line.STAMP.unpack_from(message, 1)
            self._on_arrival(arrived, message[1 + line.STAMP.size:])

    def _on_arrival(self, arrived: float, data: bytes) -> None:
        for frame in self._from_client.feed(data):
            self.last_request_s = arrived
            self._on_request(frame)

    def _on_request(self, frame: bytes) -> None:
        if self._record:
            self.wire.append(("request", frame))
        with self._lock:
            if self._unplugged:
                self.stats.ignored_unplugged += 1
                return
            if self._pending or (self._line_socket is not None
                                 and (self.last_request_s or 0.0) < self._busy_until):
                self.stats.ignored_busy += 1
                return
        if len(frame) < 4 or not rtu.crc_ok(frame) or frame[0] != self.register_map.unit:
            self.stats.ignored_bad += 1
            return
        self.stats.requests += 1
        if frame in self._value_requests:
            self._on_reply(self._answer_value(frame[1]))
            return
        self._write(self._master_b, frame)

    def _answer_value(self, function: int) -> bytes:
        """The reply to a read of exactly the value's registers: what the server's action
        answers (`_device_model`), the same bytes."""
        m = self.register_map
        try:
            length_mm = float(self.length_fn()) - self.tare_offset_mm
        except Exception:
            log.exception("fake indicator: length_fn failed")
            return rtu.exception_reply(m.unit, function, int(ExcCodes.DEVICE_FAILURE))
        return rtu.read_reply(m.unit, function, m.encode(length_mm, self.decimals))

    def _on_server_bytes(self) -> None:
        try:
            data = os.read(self._master_b, 4096)
        except (BlockingIOError, InterruptedError):
            return
        except OSError:
            return
        for frame in self._from_server.feed(data):
            self._on_reply(frame)

    def _draw(self) -> tuple[bool, bool, bool, bool, int]:
        """Fault decision for one reply: drop, exception, corrupt, delay, garbled byte index."""
        rng, f, counts = self._rng, self._faults, self._counts
        r_drop, r_exc, r_crc, r_delay = rng.random(), rng.random(), rng.random(), rng.random()
        garble_at = rng.randrange(1 << 16)
        drop = exc = crc = False
        if counts["drop"]:
            counts["drop"] -= 1
            drop = True
        elif r_drop < f.drop_probability:
            drop = True
        if not drop:
            if counts["exception"]:
                counts["exception"] -= 1
                exc = True
            elif r_exc < f.exception_probability:
                exc = True
            if counts["crc"]:
                counts["crc"] -= 1
                crc = True
            elif r_crc < f.crc_probability:
                crc = True
        delay = f.delay_s > 0 and r_delay < f.delay_probability
        return drop, exc, crc, delay, garble_at

    def _on_reply(self, frame: bytes) -> None:
        with self._lock:
            if self._unplugged:
                return
            drop, exc, crc, delay, garble_at = self._draw()
            delay_s = self._faults.delay_s
            code = self._faults.exception_code
        if drop:
            self.stats.dropped += 1
            log.debug("fake: dropped reply %s", rtu.hexstr(frame))
            return
        if exc and len(frame) >= 2:
            self.stats.exceptions += 1
            frame = rtu.exception_reply(frame[0], frame[1] & 0x7F, code)
        if crc:
            self.stats.corrupted += 1
            index = garble_at % len(frame)
            mask = (garble_at >> 8) % 255 + 1  # 1..255: the byte always changes
            frame = frame[:index] + bytes([frame[index] ^ mask]) + frame[index + 1 :]
        line_s = 0.0 if self.line_time_fn is None else float(self.line_time_fn())
        if self._line_socket is not None:  # the line process writes it at its instant
            if delay:
                self.stats.delayed += 1
            start = time.monotonic() if self.last_request_s is None else self.last_request_s
            self._busy_until = start + line_s + (delay_s if delay else 0.0)
            self._send_reply(frame, self._busy_until)
            return
        if line_s > 0 and self.last_request_s is not None:  # the line's time from the request
            line_s = max(self.last_request_s + line_s - time.monotonic(), 0.0)
        if delay:
            self.stats.delayed += 1
        if delay or line_s > 0:
            with self._lock:
                self._pending += 1
            assert self._loop is not None
            self._loop.call_later((delay_s if delay else 0.0) + line_s, self._send_delayed,
                                  frame)
        else:
            self._send_reply(frame)

    def _send_delayed(self, frame: bytes) -> None:
        with self._lock:
            self._pending -= 1
            unplugged = self._unplugged
        if not unplugged:
            self._send_reply(frame)

    def _send_reply(self, frame: bytes, not_before_s: float = 0.0) -> None:
        if self._record:
            self.wire.append(("reply", frame))
        self.stats.replies += 1
        if self._line_socket is not None:
            self._line_socket.send(line.WRITE + line.STAMP.pack(not_before_s) + frame)
        else:
            self._write(self._master_a, frame)

    @staticmethod
    def _write(fd: int, data: bytes) -> None:
        try:
            os.write(fd, data)
        except BlockingIOError:
            log.warning("fake indicator: pty buffer full, %d bytes lost", len(data))
        except OSError:
            pass

    @staticmethod
    def _counts_from(faults: FaultSpec) -> dict[str, int]:
        return {"drop": faults.drop_count, "crc": faults.crc_count,
                "exception": faults.exception_count}
