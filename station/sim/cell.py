"""The virtual cell: a robot with hidden true kinematics driving the loopback fakes.

`VirtualCell` owns the truth (`station.sim.truth`) and the motion (`station.sim.motion`)
and pushes values into the drivers' fakes, which only speak protocol:

  - `FakeIndicator` (Modbus RTU on a pty) serves the true cable length at the moment of
    each read: true kinematics, true anchor and hook, the ring-down after a move, plus
    Gaussian measurement noise (`length_noise_mm`); with [errors] (`station.sim.errors`)
    the joints bend under their loads and lag by their lost motion against the direction
    each last moved in, the links warm up, each visit of a pose scatters by the robot's
    repeatability, and the sensor reads with its scale error and moving exit point.
  - `FakeController` (RWS 1.0 or 2.0 on loopback HTTP) reports the joint angles rounded
    to `joint_resolution_deg` and the flange position its nominal model computes from the
    unrounded angles, rounded to `flange_resolution_mm`, with tool0's orientation and
    configuration (`station.sim.tool0`); moves requested through the
    StationMove handshake animate `Motion`.
  - `EgmStreamer` (UDP) streams the same joints and flange position to the station's
    EGM port, if one is given, stamped with the controller's clock.

A cell read in motion (`SimSettings.flight`, `station collect --flying --sim`) adds the
timing a flying collection identifies: the controller's clock runs `offset_ms` off the
host's (with stamping jitter), the drawstring lags the true length as a first-order
response, and each indicator reply takes an RS485 line's time
(`station.sim.flight_timing`).

The truth is for tests and the truth check of `station run --sim` only: `cell.truth`,
`cell.motion.moves`, `cell.true_length_at(t)`. Nothing of it reaches the session.
"""

from __future__ import annotations

import logging
import sys
import threading
import time
from collections.abc import Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from drivers.abb.robot_state import RobotState
from drivers.indicator.faults import FaultSpec, FaultSpecError
from drivers.indicator.registermap import GENERIC_FLOAT32
from station.config.cell import ErrorsConfig
from station.errors import StationError
from station.model.data import PoseData
from station.model.parameters import HOOK
from station.model.terms.statics import Loads
from station.robots import load_robot
from station.sim.errors import draw_errors, scatter_mm
from station.sim.flight_timing import (
    FlightTiming,
    line_time_s,
    read_frame_bytes,
    request_wire_s,
)
from station.sim.link_drift import LinkDrift
from station.sim.motion import Motion, MotionSettings
from station.sim.reading_faults import ReadingFaults
from station.sim.truth import CellTruth, make_truth

log = logging.getLogger("station.sim")

# The fakes are threads of one process (the sim process, `station.sim.process`; or a
# test's own), where a real cell's devices are machines of their own. Python hands the
# interpreter lock to a thread woken by its socket or pty only every switch interval (5 ms
# by default), so with the EGM streamer busy a Modbus reply took several of them, and
# retries; 0.5 ms keeps the fakes' replies near a real device's. The station's process
# is never patched: its fakes run elsewhere.
FAKES_SWITCH_INTERVAL_S = 0.0005
DRUM_STEP_S = 0.005  # the drawstring's lag integrated over the true length at most this apart
DRUM_MEMORY = 6.0  # time constants of the past the drum still shows (exp(-6): 0.25 %)

HOME_DEG = (0.0, 0.0, 0.0, 0.0, 30.0, 0.0)  # StationMove's initial sm_target

# Keys of a --faults spec that the cell handles; the rest go to the indicator's FaultSpec.
CELL_FAULT_KEYS = ("rws503", "egm_loss", "rws503_after", "gross", "creep", "drift", "hook",
                   "hook_after")


def poses_at_rest(settings: SimSettings, truth: CellTruth, settled: CellTruth,
                  joints_deg: np.ndarray) -> PoseData:
    """Poses at rest at `joints_deg` (N, 6) as the station would read them from a cell of
    `settings` (its readouts rounded, the flange from the controller's nominal model of
    `truth`), with their true (noise-free) cable lengths of the `settled` truth."""
    joints_deg = np.atleast_2d(np.asarray(joints_deg, float))
    read_q = quantize(joints_deg, settings.joint_resolution_deg)
    flange = quantize(truth.controller_flange_mm(joints_deg), settings.flange_resolution_mm)
    true_mm = settled.length_mm(joints_deg)
    return PoseData(read_q, true_mm, flange, source="virtual cell truth",
                    approach=np.ones_like(read_q))  # as the truth: every joint from below


@dataclass(frozen=True)
class CellFaults:
    """Faults the cell injects: indicator line faults, RWS 503 answers, EGM packet loss,
    and faults of the cable reading itself (`station.sim.reading_faults`): blocks of gross
    errors covering `gross` of the poses, and the cable zero creeping by `creep_mm`; the
    robot's link lengths drifting by `drift_mm` (`station.sim.link_drift`); and the hook
    moved on the flange by `hook_mm` (in a seeded random direction) from pose
    `hook_after` on (default: half the collection), as after a bracket knocked loose."""

    indicator: str = ""  # drivers.indicator.FaultSpec text, e.g. "crc=0.1,drop=0.05"
    rws503: int = 0  # this many requests answered 503, injected when move `rws503_after` starts
    rws503_after: int = 1
    egm_loss: float = 0.0  # probability of each EGM datagram being lost
    gross: float = 0.0  # fraction of the poses in blocks of readings off by 0.5..5 mm
    creep_mm: float = 0.0  # the cable zero creeps by this much over the collection
    drift_mm: float = 0.0  # the longest link lengthens by this much over the run
    hook_mm: float = 0.0  # the hook moves by this much on the flange ...
    hook_after: int | None = None  # ... from this pose on (None: half the collection)

    @classmethod
    def parse(cls, text: str) -> CellFaults:
        """Parse "crc=0.1,drop=0.05,rws503=1,egm_loss=0.01,gross=0.2,creep=0.3,drift=0.3"
        (indicator keys as FaultSpec)."""
        indicator: list[str] = []
        values: dict[str, float] = {}
        for item in (text or "").split(","):
            item = item.strip()
            if not item or item.lower() == "none":
                continue
            key, sep, raw = item.partition("=")
            key = key.strip().lower()
            if key in CELL_FAULT_KEYS:
                try:
                    values[key] = float(raw)
                except ValueError:
                    raise StationError(f"--faults: {key}={raw.strip()!r} is not a number") from None
                if not np.isfinite(values[key]):
                    raise StationError(f"--faults: {key}={raw.strip()!r} is not finite")
            else:
                indicator.append(item)
        spec = ",".join(indicator)
        try:
            FaultSpec.parse(spec)
        except FaultSpecError as exc:
            keys = ", ".join(CELL_FAULT_KEYS)
            raise StationError(f"--faults: {exc} (cell faults: {keys})") from None
        loss = values.get("egm_loss", 0.0)
        if not 0.0 <= loss <= 1.0:
            raise StationError(f"--faults: egm_loss={loss:g} must be a probability 0..1")
        if values.get("rws503", 0) < 0:
            raise StationError("--faults: rws503 must be >= 0")
        gross = values.get("gross", 0.0)
        if not 0.0 <= gross <= 0.5:
            raise StationError(f"--faults: gross={gross:g} must be a fraction of the poses 0..0.5")
        creep = values.get("creep", 0.0)
        if abs(creep) > 100.0:
            raise StationError(f"--faults: creep={creep:g} mm is not a creep (at most 100 mm)")
        drift = values.get("drift", 0.0)
        if abs(drift) > 10.0:
            raise StationError(f"--faults: drift={drift:g} mm is not a drift (at most 10 mm)")
        hook = values.get("hook", 0.0)
        if not 0.0 <= hook <= 50.0:
            raise StationError(f"--faults: hook={hook:g} mm must be 0..50 mm")
        after = values.get("hook_after")
        if after is not None and (after < 0 or after != int(after)):
            raise StationError(f"--faults: hook_after={after:g} must be a pose number >= 0")
        return cls(spec, int(values.get("rws503", 0)), int(values.get("rws503_after", 1)), loss,
                   gross, creep, drift, hook, None if after is None else int(after))

    def __str__(self) -> str:
        parts = [self.indicator] if self.indicator else []
        if self.rws503:
            parts.append(f"rws503={self.rws503}")
        if self.egm_loss:
            parts.append(f"egm_loss={self.egm_loss:g}")
        if self.gross:
            parts.append(f"gross={self.gross:g}")
        if self.creep_mm:
            parts.append(f"creep={self.creep_mm:g}")
        if self.drift_mm:
            parts.append(f"drift={self.drift_mm:g}")
        if self.hook_mm:
            parts.append(f"hook={self.hook_mm:g}")
            if self.hook_after is not None:
                parts.append(f"hook_after={self.hook_after}")
        return ",".join(parts) or "none"


@dataclass(frozen=True)
class SimSettings:
    """Everything that defines a virtual cell (see fixtures/cells/sim.toml, [sim])."""

    seed: int = 0
    robot: str = "irb120"
    anchor_mm: tuple[float, float, float] = (400.0, -300.0, 0.0)  # nominal (configured)
    hook_mm: tuple[float, float, float] = (25.0, 0.0, 45.0)
    cable_zero_mm: float = -50.0
    length_noise_mm: float = 0.02
    joint_resolution_deg: float = 0.01
    flange_resolution_mm: float = 0.01
    motion: MotionSettings = field(default_factory=MotionSettings)
    rws_dialect: str = "rw6"
    egm_rate_hz: float = 250.0
    faults: CellFaults = field(default_factory=CellFaults)
    n_poses: int = 120  # poses the collection will take: the gross and creep faults' layout
    errors: ErrorsConfig = field(default_factory=ErrorsConfig)  # [errors]: station.sim.errors
    loads: Loads = field(default_factory=lambda: Loads(None))  # [geometry] payload, cable pull
    flight: FlightTiming | None = None  # a cell read in motion: EGM's clock offset and
    # jitter, the drawstring's lag, the bus's line time (station.sim.flight_timing)


def quantize(values: np.ndarray, resolution: float) -> np.ndarray:
    """Round to a multiple of `resolution` (0: unchanged), as a display or readout does."""
    if resolution <= 0:
        return np.asarray(values, float)
    return np.round(np.asarray(values, float) / resolution) * resolution


class VirtualCell:
    """The virtual robot, cable sensor and their fakes; see the module docstring."""

    def __init__(self, settings: SimSettings | None = None, register_map=None) -> None:
        self.settings = s = settings or SimSettings()
        robot = load_robot(s.robot)
        loads = replace(s.loads, masses=robot.masses)
        try:
            errors = draw_errors(s.errors, robot, loads, s.seed)
        except ValueError as exc:
            raise StationError(f"virtual cell: {exc}") from None
        self.truth: CellTruth = make_truth(s.seed, s.anchor_mm, s.hook_mm, s.cable_zero_mm, robot,
                                           errors)
        self.motion = Motion(HOME_DEG, s.motion)
        self.register_map = register_map or GENERIC_FLOAT32
        self._noise = np.random.default_rng(s.seed + 1_000_003)
        self._noise_lock = threading.Lock()
        self.reading_faults = ReadingFaults(s.faults.gross, s.faults.creep_mm, s.n_poses, s.seed)
        thermal = 0.0 if errors is None else errors.thermal_mm
        self.link_drift = LinkDrift(self.truth, s.faults.drift_mm + thermal, s.n_poses)
        self._approach: list[np.ndarray] = []  # per move: sign of each joint's last motion
        # The faults and the warm-up are laid out over the poses visited: move -> visit, a
        # move the indicator was read after (a station's approach move is none).
        self._visits: dict[int, int] = {}
        hook_rng = np.random.default_rng(s.seed + 3_100_007)
        direction = hook_rng.standard_normal(3)
        self.hook_shift_mm = s.faults.hook_mm * direction / np.linalg.norm(direction)
        self.hook_after = (s.faults.hook_after if s.faults.hook_after is not None
                           else s.n_poses // 2)
        self.indicator = None
        self.controller = None
        self.egm = None
        self.reads: list[tuple[float, float]] = []  # (monotonic time, served length) per read
        self._record_reads = False
        self._switch_interval_s: float | None = None  # the process's, while the fakes run
        self._last_readout: tuple[bytes, RobotState] | None = None  # (true joints, readout)
        self._lagged: tuple[float, float, float] | None = None  # drum: (t, true, shown)
        self._egm_instant = threading.local()  # the EGM thread's sampling instant
        self._clock_rng = np.random.default_rng([s.seed, 2604])  # the EGM thread's
        self._line_rng = np.random.default_rng([s.seed, 2605])  # the indicator loop's

    # -- values the devices report ---------------------------------------------------------
    def truth_at(self, visit: int) -> CellTruth:
        """The truth at visit (pose) `visit`: its links drifted (thermal, `drift=`), its hook
        moved (`hook=`) once the collection reached pose `hook_after`."""
        truth = self.link_drift.truth_at(visit) if self.link_drift.active else self.truth
        if self.settings.faults.hook_mm and visit >= self.hook_after:
            values = truth.values.copy()
            values[HOOK] += self.hook_shift_mm
            truth = replace(truth, values=values)
        return truth

    @property
    def settled_truth(self) -> CellTruth:
        """The truth as the robot stands after the moves made so far (warm links): what
        the truth check and a validation compare with, every joint approached from below."""
        return self.truth_at(max(len(self._visits) - 1, 0))

    def approach_at(self, move: int) -> np.ndarray:
        """(6,) sign of each joint's last motion up to move `move` (+1 before any)."""
        moves = self.motion.moves
        while len(self._approach) < len(moves):
            k = len(self._approach)
            last = self._approach[-1] if self._approach else np.ones(6)
            delta = moves[k].to_deg - moves[k].from_deg
            self._approach.append(np.where(np.abs(delta) > 1e-9, np.sign(delta), last))
        return self._approach[move].copy() if 0 <= move < len(self._approach) else np.ones(6)

    def visit_of(self, move: int, register: bool = False) -> int:
        """The visit (pose) index of move `move`: the moves the indicator was read after,
        counted (an approach move, read at no time, is none); -1 before any move. With
        `register` an unread move becomes the next visit; without, it reads as that one."""
        if move < 0:
            return -1
        if move in self._visits:
            return self._visits[move]
        visit = len(self._visits)
        if register:
            self._visits[move] = visit
        return visit

    def indicator_length_mm(self) -> float:
        """What the indicator shows now: true length (with ring-down, lagged by the drum
        in a flight) plus noise. In a flight "now" is when the request's last byte reached
        the device on its line: its arrival on the pty (`FakeIndicator.last_request_s`,
        stamped by its line process) plus the request's wire time. The device samples
        then, however late the fake's thread gets to it."""
        t = time.monotonic()
        flight = self.settings.flight
        if flight is not None and self.indicator is not None:
            arrived = self.indicator.last_request_s
            t = t if arrived is None else arrived + request_wire_s(flight)
        move = self.motion.index_at(t)
        visit = self.visit_of(move, register=True)
        true = self._true_length(t, move, visit)
        if self.reading_faults.active:
            true += self.reading_faults.offset_mm(visit)
        with self._noise_lock:
            shown = self._drum(t, true)
            value = shown + float(self._noise.normal(0.0, self.settings.length_noise_mm))
            if self._record_reads:
                self.reads.append((t, value))
        return value

    def _true_length(self, t: float, move: int, visit: int) -> float:
        return float(self.true_lengths_at(np.array([t]), [move], visit)[0])

    def true_lengths_at(self, times: np.ndarray, moves: Sequence[int], visit: int
                        ) -> np.ndarray:
        """Noise-free true lengths (n,) at monotonic times, each in its move, undelayed by
        the drum (the truth of `visit`)."""
        if len(times) == 0:
            return np.zeros(0)
        truth = self.truth_at(visit)
        joints = np.array([self.motion.joints_at(float(u)) for u in times])
        if truth.errors is None:
            return truth.length_mm(joints)
        approach = np.array([self.approach_at(m) for m in moves])
        scatter = np.array([scatter_mm(truth.errors, self.settings.seed, m) for m in moves])
        return truth.length_mm(joints, approach, scatter)

    def _drum(self, t: float, true_mm: float) -> float:
        """The drawstring's first-order lag (`SimSettings.flight`) of the true length since
        the last read (at most `DRUM_MEMORY` time constants back: what came before has died
        out), the true length at most `DRUM_STEP_S` apart and linear between, each step the
        exact response to a linear input (first-order hold):
        y1 = L1 - tau s + (y0 - L0 + tau s) exp(-h / tau), s = (L1 - L0) / h."""
        flight = self.settings.flight
        if flight is None or flight.lag_ms <= 0 or self._lagged is None:
            self._lagged = (t, true_mm, true_mm)
            return true_mm
        t0, l0, y = self._lagged
        tau = flight.lag_ms * 1e-3
        if t - t0 > DRUM_MEMORY * tau:  # forgotten: at rest on the length back then
            t0 = t - DRUM_MEMORY * tau
            l0 = y = float(self.true_lengths_at(np.array([t0]), [self.motion.index_at(t0)],
                                              self.visit_of(self.motion.index_at(t0)))[0])
        n = max(int(np.ceil((t - t0) / DRUM_STEP_S)), 1)
        times = np.linspace(t0, t, n + 1)[1:]
        lengths = [*self.true_lengths_at(times[:-1], [self.motion.index_at(u) for u in times[:-1]],
                                       self.visit_of(self.motion.index_at(t))), true_mm]
        for u, l1 in zip(times, lengths, strict=True):
            h = u - t0
            slope = (l1 - l0) / h if h > 0 else 0.0
            y = l1 - tau * slope + (y - l0 + tau * slope) * float(np.exp(-h / tau))
            t0, l0 = u, l1
        self._lagged = (t, true_mm, y)
        return y

    def controller_clock_s(self) -> float:
        """The controller's clock (EGM's feedBack.time), s: without a flight the host's
        epoch clock; in a flight its own, `offset_ms` ahead of the host's monotonic clock
        (CLOCK_MONOTONIC, shared by every process of the machine), with stamping jitter."""
        now_mono = time.monotonic()
        self._egm_instant.t = now_mono
        flight = self.settings.flight
        if flight is None:
            return time.time()
        return now_mono + (flight.offset_ms + float(self._clock_rng.normal(
            0.0, flight.egm_jitter_ms))) * 1e-3

    def egm_sample_at(self, t_mono: float) -> tuple[float, RobotState]:
        """The controller's EGM sample of monotonic instant `t_mono` in a flight: its clock
        there (`offset_ms` ahead of the host's, with stamping jitter) and the robot's
        readout there (`EgmStreamer`'s sample_fn: its 4 ms cycle, however late its
        thread runs)."""
        flight = self.settings.flight
        assert flight is not None
        clock = t_mono + (flight.offset_ms + float(self._clock_rng.normal(
            0.0, flight.egm_jitter_ms))) * 1e-3
        return clock, self.readout(self.motion.joints_at(t_mono))

    def line_time_s(self) -> float:
        """One indicator read's time on the line from the request's arrival, s: both frames
        of a read of the register map's registers at the flight's baud rate plus a
        turnaround (0 without a flight)."""
        flight = self.settings.flight
        if flight is None:
            return 0.0
        return line_time_s(flight, self._line_rng,
                           read_frame_bytes(self.register_map.register_count))

    def controller_state(self) -> RobotState:
        """The robot as the controller reports it now: joints and flange position (rounded
        readouts), tool0's unit quaternion and cfx from its nominal model. In the EGM
        thread, "now" is the instant its clock was last read (`controller_clock_s`): the
        stamp and the sample are the same moment, whatever the interpreter does between."""
        q = self.motion.joints_at(getattr(self._egm_instant, "t", None))
        self._egm_instant.t = None
        return self.readout(q)

    def readout(self, true_joints_deg: np.ndarray) -> RobotState:
        # At rest the ring-down has died out to the last bit within about 31 time constants
        # and the joints repeat exactly: the 250 Hz EGM stream then reuses the last readout
        # (the forward kinematics, quaternion and cfx cost about a millisecond each time).
        key = np.asarray(true_joints_deg, float).tobytes()
        last = self._last_readout
        if last is not None and last[0] == key:
            return last[1]
        s = self.settings
        joints = quantize(true_joints_deg, s.joint_resolution_deg)
        flange_mm, quat, cfx = self.truth.controller_tool0(true_joints_deg)
        flange = quantize(flange_mm[0], s.flange_resolution_mm)
        state = RobotState(tuple(float(v) for v in joints), tuple(float(v) for v in flange),
                           tuple(float(v) for v in quat[0]), int(cfx[0]))
        self._last_readout = (key, state)  # one assignment: the EGM and RWS threads share it
        return state

    def jog_to(self, target_deg: Sequence[float]) -> None:
        """Move the robot as an operator with the teach pendant would (attended --sim)."""
        self.motion.move(target_deg, wait=True)

    def true_length_at(self, t_wall_s: float) -> float:
        """Noise-free true cable length at an epoch time (ring-down included)."""
        t = t_wall_s - self.motion.wall_offset_s
        move = self.motion.index_at(t)
        return self._true_length(t, move, self.visit_of(move))

    def reading_fault_mm_at(self, t_wall_s: float) -> float:
        """What the reading at an epoch time is off by (gross block plus creep), mm."""
        move = self.motion.index_at(t_wall_s - self.motion.wall_offset_s)
        return self.reading_faults.offset_mm(self.visit_of(move))

    def fresh_poses(self, joints_deg: np.ndarray) -> PoseData:
        """Poses at rest at `joints_deg` (N, 6) as the station would read them, with their
        TRUE (noise-free) cable lengths: the truth check of a calibration."""
        return poses_at_rest(self.settings, self.truth, self.settled_truth, joints_deg)

    # -- the fakes -------------------------------------------------------------------------
    def _move(self, target: Sequence[float]) -> None:
        index = len(self.motion.moves)
        faults = self.settings.faults
        if faults.rws503 and index == faults.rws503_after and self.controller is not None:
            self.controller.inject_status(503, faults.rws503)
            log.info("sim: injected %d RWS 503 answer(s) at move %d", faults.rws503, index)
        self.motion.move(target, wait=True)

    def start(self, egm_target_port: int | None = None, *, rws_port: int = 0,
              record_reads: bool = False, record_wire: int = 0) -> VirtualCell:
        """Start the fakes: indicator pty, RWS controller, EGM streamer (if a port is given).

        record_reads: keep (time, served length) of every indicator read in `reads`;
        record_wire: keep the last N Modbus frames in `indicator.wire` (tests). The fakes
        stay readable (stats, wire) after stop()."""
        from drivers.abb.rws.fake import FakeController  # the servers: where fakes start only
        from drivers.indicator.fake import FakeIndicator  # (the device process)

        s = self.settings
        self._record_reads = record_reads
        self._switch_interval_s = sys.getswitchinterval()
        sys.setswitchinterval(FAKES_SWITCH_INTERVAL_S)
        try:
            self.indicator = FakeIndicator(
                self.indicator_length_mm, self.register_map, FaultSpec.parse(s.faults.indicator),
                seed=s.seed, record_wire=record_wire,
                line_time_fn=self.line_time_s if s.flight is not None else None,
                line_process=s.flight is not None,
            ).start()
            self.controller = FakeController(
                s.rws_dialect, self.controller_state, self._move, port=rws_port
            ).start()
            if egm_target_port is not None:
                from drivers.abb.egm import EgmStreamer  # the server: as above

                self.egm = EgmStreamer(
                    egm_target_port, self.controller_state, rate_hz=s.egm_rate_hz,
                    loss_probability=s.faults.egm_loss, seed=s.seed,
                    clock_fn=self.controller_clock_s,
                    sample_fn=self.egm_sample_at if s.flight is not None else None,
                ).start()
        except BaseException:
            self.stop()
            raise
        return self

    def stop(self) -> None:
        self.motion.abort()
        for name in ("egm", "controller", "indicator"):
            fake = getattr(self, name)
            if fake is not None:
                try:
                    fake.stop()
                except Exception as exc:  # shutting down: report, go on with the others
                    log.warning("sim: stopping %s: %s", name, exc)
        if self._switch_interval_s is not None:
            sys.setswitchinterval(self._switch_interval_s)
            self._switch_interval_s = None

    def __enter__(self) -> VirtualCell:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    @property
    def device_path(self) -> str:
        if self.indicator is None or not self.indicator.running:
            raise StationError("virtual cell not started")
        return self.indicator.device_path

    @property
    def rws_url(self) -> str:
        if self.controller is None:
            raise StationError("virtual cell not started")
        return self.controller.url

    @property
    def ca_file(self):
        return None if self.controller is None else self.controller.ca_file
