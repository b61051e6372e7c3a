"""One collection run: a session file, the devices, and the procedure that fills it.

`CollectionRun` is what `station collect`, `station run`, the TUI and the validation and
check runs use. It is made one of two ways:

  - `CollectionRun.new(path, config, identity, plan_joints_deg, devices)`: a new session
    recording `config` (a `SessionConfig`), the plan and the devices' identity;
  - `CollectionRun.resume(path, devices, check)`: an interrupted session continued after
    `check_resume` (read-only: a refused resume leaves the file byte-identical) found it
    is the same cell, the same plan, and sim where it was sim.

Either way the length and joint sources are wrapped in `station.collect.outage.HoldingSource`
(a pulled cable pauses the pose, for at most [collect] max_outage_s, and the outage goes
to the subscribers and the session log), the session writer is subscribed first (a pose
is on disk before any front end hears of it), and `run()` runs the procedure. The caller
closes the file: complete when every plan pose is stored, else resumable.

`open_collection` does all of it for one request, opening the devices (the configured
cell's, or a virtual cell's) and closing everything at the end; `collect_session` is the
one-call form:

    outcome = collect_session(CollectRequest(cell=config, plan_joints_deg=joints,
                                             sim=SimRequest(seed=3)), Path("S.h5"))
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import threading
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from station import __version__
from station.collect.events import CollectEvent, DeviceBack, DeviceLost
from station.collect.outage import hold_sources
from station.collect.procedure import Collector, CollectSummary, SessionSubscriber
from station.collect.settings import CollectSettings
from station.collect.sources import JointReading
from station.config.cell import CellConfig, load_config
from station.config.session import SessionConfig, SimRun
from station.errors import StationError
from station.run.devices import Devices, cell_identity, open_devices
from station.session import SessionWriter, read_session

if TYPE_CHECKING:
    from station.sim.cell import VirtualCell
    from station.sim.process import SimProcess

Subscriber = Callable[[CollectEvent], None]


@dataclass(frozen=True)
class SimRequest:
    """Run on the virtual cell: seed, faults, time scale (None: the config's [sim], or on
    resume the session's)."""

    seed: int | None = None
    faults: str | None = None
    time_scale: float | None = None


def sim_run(cell: CellConfig, request: SimRequest) -> SimRun:
    """The virtual cell a request means for `cell` (its [sim] where the request is None)."""
    s = cell.sim
    return SimRun(seed=s.seed if request.seed is None else int(request.seed),
                  faults=s.faults if request.faults is None else str(request.faults),
                  time_scale=s.time_scale if request.time_scale is None
                  else float(request.time_scale))


def collect_settings(cell: CellConfig, sim: SimRun | None) -> CollectSettings:
    """[collect] with [geometry]'s cable range, time-scaled on the virtual cell."""
    settings = cell.collect_settings()
    return settings if sim is None else settings.time_scaled(sim.time_scale)


def new_session_config(cell: CellConfig, sim: SimRun | None, *, attended: bool,
                       plan_file: str = "", purpose: str = "calibration",
                       source: dict[str, Any] | None = None) -> SessionConfig:
    """What a new collection records of its cell and run: every front end's one way."""
    return SessionConfig(cell=cell, sim=sim, mode="attended" if attended else "unattended",
                         plan_file=plan_file, collect=collect_settings(cell, sim),
                         station_version=__version__, purpose=purpose, source=source)


# -- resuming: the checks, before anything is written ---------------------------------------------

@dataclass(frozen=True)
class ResumeCheck:
    """What `check_resume` found: the session's config, the cell and virtual cell to
    continue on, and the plan poses still to collect."""

    path: Path
    stored: SessionConfig
    cell: CellConfig
    sim: SimRun | None
    plan_joints_deg: np.ndarray
    todo: tuple[int, ...]
    n_done: int


def _geometry_differences(stored: CellConfig, given: CellConfig) -> list[str]:
    diffs = []
    if stored.robot != given.robot:
        diffs.append(f"robot {stored.robot} vs {given.robot}")
    a, b = stored.geometry, given.geometry
    for name in ("anchor_mm", "hook_mm", "cable_zero_mm", "cable_range_mm"):
        if not np.allclose(getattr(a, name), getattr(b, name), rtol=0, atol=1e-9):
            diffs.append(f"[geometry] {name} {getattr(a, name)} vs {getattr(b, name)}")
    serials = (stored.identity.robot_serial, given.identity.robot_serial)
    if all(serials) and serials[0] != serials[1]:
        diffs.append(f"robot serial {serials[0]} vs {serials[1]}")
    return diffs


def check_resume(path: Path, *, cell: CellConfig | None = None, sim: SimRequest | None = None,
                 plan_joints_deg: np.ndarray | None = None) -> ResumeCheck:
    """May the session at `path` be continued on `cell` (None: the cell it records),
    on the virtual cell `sim` (None: a real cell), with `plan_joints_deg` (None: its own)?
    Reads the file only; StationError says why not."""
    path = Path(path)
    if not path.is_file():
        raise StationError(f"{path}: no such session to resume")
    session = read_session(path)
    if session.complete:
        raise StationError(f"{path}: the session is complete; nothing to resume")
    stored = SessionConfig.from_json(session.config, str(path))
    if cell is None:
        if stored.cell is None:
            raise StationError(f"{path}: the session holds no cell configuration; give --config")
        cell = stored.cell
    elif stored.cell is not None:
        diffs = _geometry_differences(stored.cell, cell)
        if diffs:
            raise StationError(f"{path}: collected on another cell ({'; '.join(diffs)}); "
                               f"resume it with the cell it was collected on")
    run_sim: SimRun | None = None
    if stored.records_sim:
        if sim is None and stored.sim is not None:
            raise StationError(f"{path}: the session was collected on the virtual cell; "
                               f"resume it with --sim")
        if sim is not None and stored.sim is None:
            raise StationError(f"{path}: the session was collected on a real cell; "
                               f"resume it without --sim")
    if sim is not None:
        base = stored.sim or sim_run(cell, SimRequest())
        if sim.seed is not None and stored.sim is not None and sim.seed != stored.sim.seed:
            raise StationError(f"{path}: the session was collected on virtual cell seed "
                               f"{stored.sim.seed}, not {sim.seed}; resume with the same cell")
        run_sim = SimRun(seed=base.seed if sim.seed is None else int(sim.seed),
                         faults=base.faults if sim.faults is None else str(sim.faults),
                         time_scale=base.time_scale if sim.time_scale is None
                         else float(sim.time_scale))
    plan = session.plan_joints_deg
    if plan_joints_deg is not None:
        given = np.asarray(plan_joints_deg, float)
        if given.shape != plan.shape or not np.allclose(given, plan, rtol=0, atol=1e-9):
            raise StationError(f"the plan given is not the plan of {path} (resume without --plan)")
    done = session.done_plan_indices
    todo = tuple(i for i in range(len(plan)) if i not in done)
    return ResumeCheck(path, stored, cell, run_sim, plan, todo, len(done))


# -- the run -----------------------------------------------------------------------------------

@dataclass
class Live:
    """The newest readings the procedure took, for live displays (single writer, the
    reader copies), and the outage in progress ("" when none)."""

    lengths: collections.deque = field(default_factory=lambda: collections.deque(maxlen=50))
    joints: JointReading | None = None
    outage: str = ""


class CollectionRun:
    """A session file and the collector that fills it (module docstring).

    Make one with `new` or `resume`; subscribe front ends with `subscribe`; call `run()`
    (blocking: a worker thread in the TUI). The controls are thread-safe.
    """

    def __init__(self, writer: SessionWriter, config: SessionConfig, plan_joints_deg: np.ndarray,
                 todo: Sequence[int], devices: Devices, settings: CollectSettings, *,
                 attended: bool, resumed: bool) -> None:
        """Internal: use `new` or `resume`."""
        self.writer = writer
        self.path = Path(writer.path)
        self.config = config
        self.plan = np.asarray(plan_joints_deg, float)
        self.devices = devices
        self.settings = settings
        self.attended = attended
        self.live = Live()
        self._stopping = threading.Event()
        self.finished = threading.Event()  # set while run() is not running
        self.finished.set()
        self._subscribers: list[Subscriber] = []

        def notify(payload: DeviceLost | DeviceBack, message: str) -> None:
            lost = isinstance(payload, DeviceLost)
            self.live.outage = f"{payload.device}: {payload.error}" if lost else ""
            self.collector.report(payload, message)

        self.length, self.joints = hold_sources(
            devices.length, devices.joints, notify=notify, stopping=self._stopping.is_set,
            max_outage_s=settings.max_outage_s, on_length=self.live.lengths.append,
            on_joints=lambda reading: setattr(self.live, "joints", reading))
        mover = None if attended else devices.station_mover
        if not attended and mover is None:
            raise StationError("an unattended run moves the robot: connect the controller "
                               "(RWS, with StationMove running)")
        self.collector = Collector(self.plan, self.length, self.joints, mover, settings,
                                   todo=list(todo), resumed=resumed)
        self.collector.subscribe(SessionSubscriber(writer))
        self.summary: CollectSummary | None = None
        self.error = ""

    # -- making one ------------------------------------------------------------------------
    @classmethod
    def new(cls, path: Path, config: SessionConfig, identity: dict, plan_joints_deg: np.ndarray,
            devices: Devices) -> CollectionRun:
        """A new session at `path` (its directory is made): attended as `config.mode`
        says, with `config.collect` (default: the cell's) as the procedure's settings."""
        if config.cell is None:
            raise StationError(f"{path}: a collection needs the cell configuration")
        if config.collect is None:
            config = dataclasses.replace(config, collect=collect_settings(config.cell, config.sim))
        if not config.station_version:
            config = dataclasses.replace(config, station_version=__version__)
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        writer = SessionWriter.create(path, identity, config.to_json(), plan_joints_deg)
        try:
            return cls(writer, config, plan_joints_deg, range(len(plan_joints_deg)), devices,
                       config.collect, attended=config.attended, resumed=False)
        except BaseException:
            writer.close()
            raise

    @classmethod
    def resume(cls, check: ResumeCheck, devices: Devices, *, attended: bool) -> CollectionRun:
        """Continue the session `check_resume` approved (this appends its `resume` event)."""
        writer = SessionWriter.resume(check.path)
        try:
            if writer.done_plan_indices != frozenset(range(len(check.plan_joints_deg))) - set(
                    check.todo):
                raise StationError(f"{check.path}: changed since it was checked for resuming")
            settings = collect_settings(check.cell, check.sim)
            return cls(writer, check.stored, writer.plan_joints_deg, check.todo, devices,
                       settings, attended=attended, resumed=True)
        except BaseException:
            writer.close()
            raise

    # -- running ---------------------------------------------------------------------------
    def subscribe(self, subscriber: Subscriber) -> Callable[[], None]:
        """Hear every event, after the session writer; returns the unsubscribe function."""
        return self.collector.subscribe(subscriber)

    def run(self) -> CollectSummary:
        """Run the procedure to its end (blocking)."""
        self.finished.clear()
        try:
            self.summary = self.collector.run()
        finally:
            self._stopping.set()
            self.finished.set()
        return self.summary

    @property
    def missing(self) -> list[int]:
        """Plan poses not stored yet."""
        done = self.writer.done_plan_indices
        return [i for i in range(len(self.plan)) if i not in done]

    def again(self) -> CollectionRun:
        """A new run over the plan poses still missing (the skipped ones), same open file;
        subscribe to it anew."""
        return CollectionRun(self.writer, self.config, self.plan, self.missing, self.devices,
                             self.settings, attended=self.attended, resumed=False)

    def stop(self) -> None:
        """Stop after the current pose; a wait for a pulled device gives up at once."""
        self._stopping.set()
        self.collector.stop()

    def close(self, complete: bool, wait_s: float = 120.0) -> None:
        """Close the session file: complete, or resumable. A run still going is stopped and
        waited for first (the pose in progress is finished)."""
        if not self.finished.is_set():
            self.stop()
            self.finished.wait(wait_s)
        self.writer.close(complete=complete)


# -- one request, devices and all -------------------------------------------------------------

@dataclass(frozen=True)
class OpenCell:
    """Devices a front end already has open and keeps (the TUI's setup bench,
    `station.run.devices.Devices`): a collection runs on them and leaves them open.
    virtual_cell: the running `station.sim.cell.VirtualCell` they are on (None: a real
    cell), whose truth a validation asks."""

    devices: Devices
    virtual_cell: VirtualCell | SimProcess | None = None


@dataclass(frozen=True)
class CollectRequest:
    """What to collect. New: `cell` (None: fixtures/cells/sim.toml) and the plan. Resume:
    `cell` None continues on the cell the session records; a plan, if given, must be its
    plan. `sim` None: the configured (real) devices. `given`: run on devices already open
    (`sim` then only says what the session records of the virtual cell they are on)."""

    cell: CellConfig | None = None
    plan_joints_deg: np.ndarray | None = None
    plan_file: str = ""
    sim: SimRequest | None = None
    attended: bool = False
    resume: bool = False
    operator: str = ""  # overrides the cell's [identity] operator
    purpose: str = "calibration"
    source: dict[str, Any] | None = None  # what the poses are for (a validation's plan)
    given: OpenCell | None = None


@dataclass
class CollectOutcome:
    """What `collect_session` did: the summary, whether the file was closed complete, the
    session's path and config, and the virtual cell (stopped; its truth still answers)."""

    summary: CollectSummary
    complete: bool
    path: Path
    config: SessionConfig
    cell: VirtualCell | SimProcess | None = None


@contextlib.contextmanager
def open_collection(request: CollectRequest, out: Path
                    ) -> Iterator[tuple[CollectionRun, VirtualCell | SimProcess | None]]:
    """Open the devices (the cell's, or a started virtual cell's) and the session (new or
    resumed); yield (run, virtual cell or None). On leaving, the session is closed complete
    when the run went to the end of its poses (a skipped pose stays skipped, its reason in
    the log), else resumable; then the devices and the cell are closed."""
    out = Path(out)
    check = None
    if request.resume:
        check = check_resume(out, cell=request.cell, sim=request.sim,
                             plan_joints_deg=request.plan_joints_deg)
        cell_config, sim = check.cell, check.sim
        attended = request.attended and check.stored.mode != "unattended"
    else:
        cell_config = request.cell or load_config(None)
        if request.plan_joints_deg is None:
            raise StationError("collect needs --plan PLAN.csv (or --resume)")
        if out.exists():
            raise StationError(f"{out}: already exists; use --resume to continue it, or "
                               f"another --out")
        sim = None if request.sim is None else sim_run(cell_config, request.sim)
        attended = request.attended
    n_poses = len(check.todo) if check is not None else len(request.plan_joints_deg)
    devices, cell = _devices(request, cell_config, sim, attended, n_poses)
    run = None
    try:
        if check is not None:
            run = CollectionRun.resume(check, devices, attended=attended)
        else:
            config = new_session_config(cell_config, sim, attended=attended,
                                        plan_file=request.plan_file, purpose=request.purpose,
                                        source=request.source)
            identity = _identity(devices, cell_config)
            if request.operator:
                identity["operator"] = request.operator
            run = CollectionRun.new(out, config, identity, request.plan_joints_deg, devices)
        yield run, cell
    finally:
        try:
            if run is not None:
                run.writer.close(complete=run.summary is not None and not run.summary.stopped)
        finally:
            if request.given is None:  # given devices (and their cell) stay the caller's
                devices.close()
                if cell is not None:
                    cell.stop()


def _devices(request: CollectRequest, cell_config: CellConfig, sim: SimRun | None,
             attended: bool, n_poses: int) -> tuple[Devices, VirtualCell | SimProcess | None]:
    """(devices, virtual cell or None) for a collection: the given ones, a started virtual
    cell's, or the configured cell's."""
    if request.given is not None:
        return request.given.devices, request.given.virtual_cell
    if sim is not None:
        from station.run.sim_cell import open_sim, sim_settings  # the simulator: scipy, --sim only

        cell, devices = open_sim(cell_config, sim_settings(
            cell_config, seed=sim.seed, faults=sim.faults, time_scale=sim.time_scale,
            n_poses=n_poses), attended=attended)
        return devices, cell
    return open_devices(cell_config, attended=attended), None


def _identity(devices: Devices, cell_config: CellConfig) -> dict[str, Any]:
    """The session identity the devices found when they were opened together, else (opened
    one by one, by the TUI's setup) the cell's as `open_devices` makes it."""
    if devices.identity:
        return dict(devices.identity)
    rws = devices.rws
    return cell_identity(cell_config, cell_config.register_map(),
                         controller_url=rws.url if rws is not None else cell_config.rws.url,
                         robotware=None if rws is None else rws.rw)


def collect_session(request: CollectRequest, out: Path,
                    subscribers: Sequence[Subscriber] = (),
                    on_run: Callable[[CollectionRun], None] | None = None) -> CollectOutcome:
    """Collect (or resume) one session with `subscribers` listening; blocking. on_run: told
    the run before it starts (a front end that shows it, or may stop it)."""
    with open_collection(request, out) as (run, cell):
        for subscriber in subscribers:
            run.subscribe(subscriber)
        if on_run is not None:
            on_run(run)
        summary = run.run()
    return CollectOutcome(summary, not summary.stopped, run.path, run.config, cell)
