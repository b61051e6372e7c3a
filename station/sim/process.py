"""The virtual cell as separate devices: its fakes in a process of their own.

    with SimProcess(settings, register_map, egm_port=listener.port) as cell:
        cell.device_path, cell.rws_url      # the station talks to these, as at a real cell
        cell.fresh_poses(q), cell.settled_truth, cell.flight   # the truth, on request

`SimProcess` starts `station.sim.device_process` (a fresh interpreter: the fakes have
their own interpreter lock, their own scheduling and the controller its own clock) and
talks to it over a pipe: one pickled request, one pickled answer. The station's process
then holds only the station. A fake that fails inside (`drivers.loopback`) is told to
this process as it happens and recorded here under its address, so that the station's
client names the failure. The child lives while the pipe is open: it ends when
`stop()` closes it, when the station's process dies however it dies (the pipe's end,
PR_SET_PDEATHSIG, its parent's id), never on the terminal's Ctrl-C (its own session).
The truth is read only through the requests the truth checks need; `stop` keeps the
truth as it stood, for the truth check that follows a collection.
"""

from __future__ import annotations

import os
import pickle
import subprocess
import sys
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np

from drivers import loopback
from station.errors import StationError
from station.sim.cell import SimSettings, poses_at_rest
from station.sim.device_process import DEVICE_MEMBERS, Hello

START_TIMEOUT_S = 30.0  # the child's imports and its fakes' start on a busy machine
STOP_TIMEOUT_S = 5.0


class DeviceProxy:
    """One fake of the process (`device_process.DEVICE_MEMBERS`: the controller's pendant
    controls, the indicator's cable), its methods and values asked of the process."""

    def __init__(self, cell: SimProcess, device: str, members: frozenset[str]) -> None:
        self._cell, self._device, self._members = cell, device, members

    def __getattr__(self, member: str) -> Any:
        if member.startswith("_") or member not in self._members:
            raise AttributeError(f"the virtual cell's {self._device} has no {member!r} here")
        if member in {"files", "unplugged", "stats", "failure"}:
            return self._cell.ask("device", self._device, member, ())
        return lambda *args: self._cell.ask("device", self._device, member, args)


def _record_failures(events_fd: int) -> None:
    """Record here each fake's failure the process tells (`device_process._tell_failures`),
    under the address the station's clients open (`drivers.loopback`)."""
    with os.fdopen(events_fd, "r", encoding="utf-8") as events:
        for line in events:
            address, _, text = line.rstrip("\n").partition("\t")
            fake, _, described = text.partition(" failed inside: ")
            name, _, message = described.partition(": ")
            exc = type(name or "Exception", (Exception,), {})(message)
            loopback.record_failure(address, fake, exc)


class SimProcess:
    """A virtual cell served by a child process (module docstring); its methods mirror
    `VirtualCell`'s for the truth checks and the attended jog."""

    def __init__(self, settings: SimSettings, register_map: Any = None, *,
                 egm_port: int | None = None, rws_port: int = 0,
                 record_reads: bool = False) -> None:
        self.settings = settings
        self.record_reads = record_reads
        self.register_map = register_map
        self.egm_port = egm_port
        self.rws_port = rws_port
        self._proc: subprocess.Popen[bytes] | None = None
        self._lock = threading.Lock()
        self._addresses: dict[str, Any] = {}
        self._last: dict[str, Any] = {}  # the truth as the process ended (`stop`)

    # -- the process -----------------------------------------------------------------------
    def start(self) -> SimProcess:
        """Start the child and wait for its fakes' addresses; StationError if it fails."""
        env = dict(os.environ)
        root = str(Path(__file__).resolve().parents[2])
        env["PYTHONPATH"] = os.pathsep.join(p for p in (root, env.get("PYTHONPATH")) if p)
        events_r, events_w = os.pipe()
        try:
            self._proc = subprocess.Popen(
                [sys.executable, "-m", "station.sim.device_process"], stdin=subprocess.PIPE,
                stdout=subprocess.PIPE, env=env, start_new_session=True, close_fds=True,
                pass_fds=(events_w,))
        finally:
            os.close(events_w)
        threading.Thread(target=_record_failures, args=(events_r,), daemon=True,
                         name="sim failures").start()
        hello = Hello(self.settings, self.register_map, self.egm_port, self.rws_port,
                      os.getpid(), threading.current_thread() is threading.main_thread(),
                      self.record_reads, events_w)
        timer = threading.Timer(START_TIMEOUT_S, self._kill)
        timer.start()
        try:
            self._write(hello)
            ok, value = self._read()
        except (EOFError, OSError, pickle.UnpicklingError):
            ok, value = False, "the virtual cell's process ended before its fakes started"
        finally:
            timer.cancel()
        if not ok:
            self.stop()
            raise StationError(str(value))
        self._addresses = value
        return self

    def _kill(self) -> None:
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()

    def _write(self, message: Any) -> None:
        assert self._proc is not None and self._proc.stdin is not None
        pickle.dump(message, self._proc.stdin, protocol=pickle.HIGHEST_PROTOCOL)
        self._proc.stdin.flush()

    def _read(self) -> Any:
        assert self._proc is not None and self._proc.stdout is not None
        return pickle.load(self._proc.stdout)

    def ask(self, name: str, *args: Any) -> Any:
        """The cell's answer to `name` (`device_process.ALLOWED`) with `args`."""
        with self._lock:
            if self._proc is None or self._proc.poll() is not None:
                raise StationError("the virtual cell's process is not running")
            try:
                self._write((name, args))
                ok, value = self._read()
            except (EOFError, OSError, pickle.UnpicklingError):
                raise StationError("the virtual cell's process ended") from None
        if not ok:
            raise StationError(f"the virtual cell: {value}")
        return value

    @property
    def pid(self) -> int | None:
        return None if self._proc is None else self._proc.pid

    @property
    def running(self) -> bool:
        return self._proc is not None and self._proc.poll() is None

    def stop(self) -> None:
        """Keep the truth as it stands (the truth checks that follow a collection read
        it), close the pipe (the child stops its fakes and exits); kill it if it does
        not."""
        if self.running and self._addresses and not self._last:
            try:
                self._last = {name: self.ask(name) for name in ("truth", "settled_truth",
                                                                "moves")}
            except StationError:
                self._last = {}
        proc, self._proc = self._proc, None
        if proc is None:
            return
        for address in (self._addresses.get("device_path"), self._addresses.get("rws_url")):
            if address:
                loopback.clear(address)  # the pty's name may be reused
        for stream in (proc.stdin, proc.stdout):
            try:
                if stream is not None:
                    stream.close()
            except OSError:
                pass
        try:
            proc.wait(STOP_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()

    def __enter__(self) -> SimProcess:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    # -- the devices' addresses ------------------------------------------------------------
    @property
    def device_path(self) -> str:
        if not self._addresses:
            raise StationError("virtual cell not started")
        return str(self._addresses["device_path"])

    @property
    def rws_url(self) -> str:
        if not self._addresses:
            raise StationError("virtual cell not started")
        return str(self._addresses["rws_url"])

    @property
    def ca_file(self) -> str | None:
        return self._addresses.get("ca_file")

    # -- the truth and the pendant (VirtualCell's names) -----------------------------------
    def _value(self, name: str) -> Any:
        return self._last[name] if name in self._last and not self.running else self.ask(name)

    @property
    def truth(self) -> Any:
        return self._value("truth")

    @property
    def settled_truth(self) -> Any:
        return self._value("settled_truth")

    @property
    def flight(self) -> Any:
        """The flight's timing truth (`FlightTiming`) or None."""
        return self.settings.flight

    def fresh_poses(self, joints_deg: np.ndarray) -> Any:
        """`VirtualCell.fresh_poses`, asked of the process or, once it stopped, from the
        truth it left."""
        if not self.running and self._last:
            return poses_at_rest(self.settings, self._last["truth"],
                                 self._last["settled_truth"], joints_deg)
        return self.ask("fresh_poses", np.asarray(joints_deg, float))

    def true_length_at(self, t_wall_s: float) -> float:
        return float(self.ask("true_length_at", float(t_wall_s)))

    def reading_fault_mm_at(self, t_wall_s: float) -> float:
        return float(self.ask("reading_fault_mm_at", float(t_wall_s)))

    def jog_to(self, target_deg: Sequence[float]) -> None:
        self.ask("jog_to", [float(v) for v in target_deg])

    def moves(self) -> list[Any]:
        return self._value("moves")

    def indicator_stats(self) -> dict[str, int] | None:
        return self.ask("indicator_stats")

    @property
    def controller(self) -> DeviceProxy:
        """The fake controller's pendant controls (operation mode, RAPID, its program)."""
        return DeviceProxy(self, "controller", DEVICE_MEMBERS["controller"])

    @property
    def indicator(self) -> DeviceProxy:
        """The fake indicator's cable (unplug, replug) and its counts."""
        return DeviceProxy(self, "indicator", DEVICE_MEMBERS["indicator"])

    def unplug_indicator(self) -> None:
        """The indicator's cable pulled: it answers nothing until `replug_indicator`."""
        self.ask("unplug_indicator")

    def replug_indicator(self) -> None:
        self.ask("replug_indicator")

    def reads(self) -> list[tuple[float, float]]:
        """(monotonic sampling instant, served length) of every indicator read, when the
        process was started with `record_reads`."""
        return self.ask("reads")
