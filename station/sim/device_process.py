"""The virtual cell's own process: its fakes served as a cell's devices, its truth on request.

    python -m station.sim.device_process      # started by `station.sim.process.SimProcess`

The parent writes one pickled `Hello` (the cell's settings, the register map, the EGM port
to stream to, the RWS port) to this process's stdin; the process starts a `VirtualCell`
(the indicator on a pty, RWS on loopback HTTP, EGM to UDP), answers with the addresses of
its fakes, then serves the parent's requests (`ALLOWED`, one pickled `(name, args)` a line
of the pipe, one pickled `(ok, value)` back) until its stdin closes: the parent is gone.
The parent's death also ends it by the kernel's PR_SET_PDEATHSIG (Linux) and by a check
of the parent's id; SIGINT (a Ctrl-C at the parent's terminal) is ignored, SIGTERM stops.
The truth never leaves the process except in an answer to a request.
"""

from __future__ import annotations

import ctypes
import logging
import os
import pickle
import signal
import sys
import threading
from dataclasses import dataclass
from typing import IO, Any

from drivers import loopback
from drivers.indicator.registermap import RegisterMap
from station.sim.cell import SimSettings, VirtualCell

log = logging.getLogger("station.sim")

PR_SET_PDEATHSIG = 1
PARENT_CHECK_S = 0.5  # how often the parent's id is checked
FAILURE_CHECK_S = 0.05  # how often the fakes' failures are looked for

# the fakes' own controls a test may use, as an operator at the pendant or the cable would
DEVICE_MEMBERS = {
    "controller": frozenset({"set_operation_mode", "set_rapid_running", "modules", "files",
                             "inject_status"}),
    "indicator": frozenset({"unplug", "replug", "unplugged", "stats", "failure"}),
}

# what the parent may ask: the cell's attributes (values) and methods (called with args)
ALLOWED = frozenset({"truth", "settled_truth", "fresh_poses", "jog_to", "true_length_at",
                     "reading_fault_mm_at", "moves", "indicator_stats", "flight", "egm_sent",
                     "reads", "unplug_indicator", "replug_indicator", "device"})


@dataclass(frozen=True)
class Hello:
    """What the parent tells the process once: the cell and where to stream EGM."""

    settings: SimSettings
    register_map: RegisterMap | None
    egm_port: int | None
    rws_port: int
    parent_pid: int
    death_signal: bool  # PR_SET_PDEATHSIG: only when the parent's main thread started it
    record_reads: bool = False  # keep (sampling instant, served length) of every read
    events_fd: int | None = None  # a pipe to the parent: a fake's failure, as it happens


def _die_with_parent(hello: Hello) -> None:
    if hello.death_signal and sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
        except (OSError, AttributeError) as exc:  # the pipe and the id check remain
            log.warning("sim process: no PR_SET_PDEATHSIG (%s)", exc)

    def watch() -> None:
        while os.getppid() == hello.parent_pid:
            threading.Event().wait(PARENT_CHECK_S)
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="sim parent watch", daemon=True).start()
    if os.getppid() != hello.parent_pid:  # the parent went before the signal was set
        raise SystemExit(0)


def _tell_failures(cell: VirtualCell, events_fd: int) -> None:
    """Tell the parent the first failure of a fake (`drivers.loopback`: recorded in this
    process, under its address) as one line "address\tline", so that its client, which
    asks its own process's record, names it instead of blaming the wiring."""
    addresses = [cell.device_path, cell.rws_url]
    out = os.fdopen(events_fd, "w", encoding="utf-8")

    def watch() -> None:
        told: set[str] = set()
        while len(told) < len(addresses):
            for address in addresses:
                line = loopback.failure(address)
                if line is not None and address not in told:
                    told.add(address)
                    try:
                        out.write(f"{address}\t{line}\n")
                        out.flush()
                    except OSError:
                        return
            threading.Event().wait(FAILURE_CHECK_S)

    threading.Thread(target=watch, name="sim failure watch", daemon=True).start()


def _answer(cell: VirtualCell, name: str, args: tuple[Any, ...]) -> Any:
    if name not in ALLOWED:
        raise ValueError(f"the virtual cell's process does not answer {name!r}")
    if name == "moves":
        return list(cell.motion.moves)
    if name == "indicator_stats":
        return None if cell.indicator is None else cell.indicator.stats.as_dict()
    if name == "flight":
        return cell.settings.flight
    if name == "egm_sent":
        return None if cell.egm is None else cell.egm.sent
    if name == "reads":
        return list(cell.reads)
    if name == "device":  # (device, member, args): a fake's own control
        device, member, call_args = args
        if member not in DEVICE_MEMBERS.get(device, ()):
            raise ValueError(f"the virtual cell's {device} does not answer {member!r}")
        value = getattr(getattr(cell, device), member)
        return value(*call_args) if callable(value) else value
    if name in ("unplug_indicator", "replug_indicator"):  # a pulled cable, plugged back
        if cell.indicator is not None:
            getattr(cell.indicator, name.split("_")[0])()
        return None
    value = getattr(cell, name)
    return value(*args) if callable(value) else value


def _send(out: IO[bytes], message: Any) -> None:
    try:
        data = pickle.dumps(message, protocol=pickle.HIGHEST_PROTOCOL)
    except Exception as exc:  # whole or nothing: a half-written answer would end the pipe
        data = pickle.dumps((False, f"the answer cannot be sent: {exc}"))
    out.write(data)
    out.flush()


def serve(inp: IO[bytes], out: IO[bytes]) -> int:
    """Start the cell the parent describes and answer it until stdin closes."""
    hello: Hello = pickle.load(inp)
    _die_with_parent(hello)
    cell = VirtualCell(hello.settings, hello.register_map)
    try:
        cell.start(hello.egm_port, rws_port=hello.rws_port, record_reads=hello.record_reads)
    except Exception as exc:
        cell.stop()
        _send(out, (False, f"the virtual cell did not start: {exc}"))
        return 1
    if hello.events_fd is not None:
        _tell_failures(cell, hello.events_fd)
    try:
        _send(out, (True, {"device_path": cell.device_path, "rws_url": cell.rws_url,
                           "ca_file": None if cell.ca_file is None else str(cell.ca_file),
                           "pid": os.getpid()}))
        while True:
            try:
                name, args = pickle.load(inp)
            except (EOFError, OSError, pickle.UnpicklingError):
                return 0  # the parent closed the pipe, or died
            try:
                reply = (True, _answer(cell, name, args))
            except Exception as exc:  # told to the parent, which raises it there
                reply = (False, f"{type(exc).__name__}: {exc}")
            try:
                _send(out, reply)
            except (BrokenPipeError, OSError):
                return 0
    finally:
        cell.stop()


def main() -> int:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the station handles its terminal's Ctrl-C
    signal.signal(signal.SIGTERM, lambda signum, frame: sys.exit(0))
    logging.basicConfig(level=logging.WARNING, format="sim: %(message)s")
    out = os.fdopen(os.dup(sys.stdout.fileno()), "wb")  # the answers' channel
    os.dup2(sys.stderr.fileno(), sys.stdout.fileno())  # anything printed goes to stderr
    return serve(sys.stdin.buffer, out)


if __name__ == "__main__":
    raise SystemExit(main())
