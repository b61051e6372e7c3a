"""The setup screen's device work on threads: starting the virtual cell, connecting and
testing the devices one by one (`station.tui.devices.DeviceBench`), and their live readout.

Each ends in messages to the screen: `SimStarted` with the configuration that points at
the virtual cell's fakes, `DeviceShown` per device as its test ends, `Tested` once all
are (the app's `bench` then holds them), `LiveRead` with every device's status and which
answered before. A device problem is a `Notice`, never an error that takes the screen
down; a loopback fake that broke inside is `Fatal`.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

from textual.message import Message

from drivers.errors import FakeFailed
from station.tui.screen_worker import ScreenWorker

if TYPE_CHECKING:
    from station.config.cell import CellConfig
    from station.tui.devices import DeviceStatus


class BenchWorker(ScreenWorker):
    """The device threads of the setup screen (module docstring)."""

    class SimStarted(Message, bubble=False):
        def __init__(self, config: CellConfig) -> None:
            super().__init__()
            self.config = config

    class DeviceShown(Message, bubble=False):
        def __init__(self, status: DeviceStatus) -> None:
            super().__init__()
            self.status = status

    class Tested(Message, bubble=False):
        """Every device was tried (the app's bench holds those that answered)."""

    class LiveRead(Message, bubble=False):
        def __init__(self, statuses: dict[str, DeviceStatus], before: dict[str, bool]) -> None:
            super().__init__()
            self.statuses, self.before = statuses, before

    def start_sim(self) -> None:
        self.in_thread(self._start_sim, group="setup")

    def connect(self, config: CellConfig, attended: Callable[[], bool]) -> None:
        """Close the app's devices and open and test each of `config`'s in turn;
        `attended()` is the mode when the controller is connected (the operator may
        switch it while the indicator is tested)."""
        self.in_thread(lambda: self._connect(config, attended), group="setup")

    def read_live(self) -> None:
        self.in_thread(self._read_live, group="live")

    def _start_sim(self) -> None:
        try:
            config = self.screen.app.start_sim()
        except Exception as exc:  # a cell that cannot start: say so, stay up
            self.notice(f"virtual cell did not start: {exc}", severity="error", timeout=10)
            return
        self.post(BenchWorker.SimStarted(config))

    def _connect(self, config: CellConfig, attended: Callable[[], bool]) -> None:
        # reason: the drivers (httpx with drivers.abb.rws) load on this thread, after the
        # setup screen's first paint
        from station.tui.devices import DeviceBench

        app = self.screen.app
        try:
            old, app.bench = app.bench, None
            if old is not None:
                old.close()
            bench = DeviceBench(config, egm_listener=app.egm_listener)
            for connect in (bench.connect_indicator, lambda: bench.connect_rws(attended()),
                            bench.connect_egm):
                self.post(BenchWorker.DeviceShown(connect()))
            app.bench = bench
        except FakeFailed as exc:
            self.post(ScreenWorker.Fatal(exc))
        except Exception as exc:  # never let a device problem take the screen down
            self.notice(f"device test failed: {exc}", severity="error")
        finally:
            self.post(BenchWorker.Tested())

    def _read_live(self) -> None:
        bench = self.screen.app.bench
        if bench is None:
            return
        before = {n: s.ok for n, s in bench.status.items()}
        try:
            statuses = bench.read_live()
        except FakeFailed as exc:
            self.post(ScreenWorker.Fatal(exc))
            return
        except Exception as exc:  # a readout problem is shown, never raised
            self.notice(f"live readout: {exc}", severity="error")
            return
        self.post(BenchWorker.LiveRead(statuses, before))
