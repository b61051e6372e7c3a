"""`station collect --flying SECONDS --out F.h5`: a flying collection through the devices.

Plan the flying path for the cell (`station.plan.flying`), open the cell's devices (a
real cell's, or with --sim a virtual cell in its own process whose fakes move and stream
in real time with a flight's timing: `SimSettings.flight`), fly it
(`station.collect.flying`) and store both raw streams with their clocks in F.h5
(`station.session.streams`); `station identify F.h5` then identifies it. The virtual cell
runs at time scale 1 here: its EGM streams at 250 Hz of wall time.

A flight stopped early (Ctrl-C: `stop`) leaves F.h5 incomplete; `resume` restarts it at
the start of the move the stored joints end in (`station.collect.flying.restart_move`),
the robot going back there unrecorded: a second piece of the streams, identified piece by
piece. The stored readings are never touched.

`fly_cell` is that flight on an opened cell, and `fly_through_drivers` the flight of
`station run --sim --flying` (the same, on the virtual cell, a complete stored flight not
flown again).
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from drivers.errors import DeviceError
from station.collect.flying import collect_flying, restart_move
from station.config.cell import CellConfig
from station.errors import StationError
from station.plan.flying import DEFAULT_MAX_CABLE_SPEED_MM_S, make_flying_plan
from station.run.devices import open_devices
from station.run.flying.flight import Flown, plan_json
from station.run.sim_cell import open_sim, sim_settings
from station.session.streams import StreamWriter, read_streams
from station.sim.flight_timing import draw_timing

# StationMove's arrival polled at most this often in flight: at a fine point the robot
# waits at most this long, and RWS is not asked 200 times a second (which takes the
# processor from the reading loop here and from the controller)
FLIGHT_POLL_S = 0.02


@dataclass(frozen=True)
class FlyingCollectRequest:
    cell: CellConfig
    seconds: float
    sim_seed: int | None = None  # --sim: the virtual cell's seed (None: [sim] seed)
    sim: bool = False
    max_cable_speed_mm_s: float | None = None  # None: the plan's default
    resume: bool = False  # restart the stopped flight in `out`


def _stored_flight(out: Path, path: Any) -> Any:
    """The stored flight `out` that a resume continues (`session.streams.read_streams`),
    refused (StationError, one line) when there is none or it flew another path."""
    if not out.exists():
        raise StationError(f"{out}: no flying collection to resume")
    stored = read_streams(out)
    if stored.plan.get("waypoints_deg") != path.waypoints_deg.tolist():
        raise StationError(f"{out}: its path is not the one asked for (--flying and --seed "
                           f"as when it started, and the same cell)")
    return stored


def _restart_at(out: Path, path: Any, resume: bool) -> int:
    """The move a flight starts at: 0 for a new one; for `resume`, the move the stored
    joints end in (the file only read: StationError, one line, for what cannot resume)."""
    if not resume:
        return 0
    stored = _stored_flight(out, path)
    if stored.complete:
        raise StationError(f"{out}: the flight is complete; identify it with: station "
                           f"identify {out} --out CAL.json")
    last = stored.stream.joints_deg[-1] if stored.stream.time_s.size else None
    return restart_move(path, last)


@dataclass(frozen=True)
class Flight:
    """A flight on the cell: what `collect_flying` stored, whether the path was finished,
    and the virtual cell (stopped, its truth kept for the truth checks; None at a real
    cell) with its timing truth (not in the file)."""

    collected: Any  # station.collect.flying.FlyingCollected
    complete: bool
    cell: Any
    truth: dict[str, float] | None


def fly_cell(config: CellConfig, path: Any, out: Path, *, sim: bool, seed: int,
             max_cable_speed_mm_s: float, resume: bool = False,
             report: Callable[[str], None] = print,
             stop: threading.Event | None = None) -> Flight:
    """Open the cell's devices (with `sim` a virtual cell in its own process at time scale
    1), fly `path` into `out` from its start or, with `resume`, from the move the stored
    joints end in (module docstring), and close them."""
    config = dataclasses.replace(config, rws=dataclasses.replace(
        config.rws, poll_s=max(config.rws.poll_s, FLIGHT_POLL_S)))
    start_move = _restart_at(out, path, resume)
    truth: dict[str, float] | None = None
    with _open(config, sim, seed) as (devices, cell):
        writer = (StreamWriter.resume(out) if resume else
                  StreamWriter.create(out, config.to_json(), plan_json(path,
                                                                       max_cable_speed_mm_s)))
        complete = False
        try:
            if start_move:
                at_s = path.knot_times_s[start_move]
                report(f"flying: restarting the path at move {start_move + 1} of "
                       f"{len(path.waypoints_deg) - 1} ({at_s:.1f} s of "
                       f"{path.duration_s:.1f} s), where the stored joints end")
            collected = collect_flying(path, devices, writer,
                                       move_timeout_s=config.collect.move_timeout_s,
                                       report=report, start_move=start_move, stop=stop)
            complete = not collected.stopped
        finally:
            writer.close(complete=complete)
        if cell is not None:
            flight = cell.flight
            truth = {"offset_ms": flight.offset_ms, "lag_ms": flight.lag_ms}
    return Flight(collected, complete, cell, truth)


def collect_flying_cell(request: FlyingCollectRequest, out: Path, *,
                        report: Callable[[str], None] = print,
                        stop: threading.Event | None = None) -> dict[str, Any]:
    """Plan, open, fly, store (module docstring); returns what was stored and, on the
    virtual cell, its timing truth (not in the file)."""
    config = request.cell
    seed = config.sim.seed if request.sim_seed is None else int(request.sim_seed)
    max_speed = request.max_cable_speed_mm_s or DEFAULT_MAX_CABLE_SPEED_MM_S
    plan = make_flying_plan(config.plan_settings(n=120, seed=seed), request.seconds, max_speed)
    report(f"plan: flying path through {plan.n_waypoints} D-optimal poses, "
           f"{plan.path.duration_s:.1f} s (approach {plan.approach_s:.1f} s), cable up to "
           f"{plan.check.max_cable_speed_mm_s:.0f} mm/s (limit {max_speed:g})")
    flight = fly_cell(config, plan.path, out, sim=request.sim, seed=seed,
                      max_cable_speed_mm_s=max_speed, resume=request.resume, report=report,
                      stop=stop)
    collected, truth = flight.collected, flight.truth
    report(collected_line(collected, out))
    if truth is not None:
        report(f"virtual cell: the controller's clock runs {truth['offset_ms']:.3f} ms ahead "
               f"of the host's monotonic clock (the offset identify finds), the drawstring "
               f"lags {truth['lag_ms']:.3f} ms (its truth: not in {out.name})")
    return {"collected": dataclasses.asdict(collected), "truth": truth,
            "n_waypoints": plan.n_waypoints, "path_s": plan.path.duration_s,
            "complete": flight.complete}


def collected_line(collected: Any, out: Path) -> str:
    """What a flight stored, in one line."""
    rate = collected.readings / max(collected.robot_time_s, 1e-9)
    return (f"collect: flying {collected.robot_time_s:.1f} s, {collected.readings} readings "
            f"({rate:.0f}/s, a read {collected.read_ms:.2f} ms from request to reply; "
            f"{collected.failed_reads} failed, {collected.late_replies} left out for a late "
            f"reply), {collected.egm_samples} EGM samples "
            f"(clock: {collected.egm_clock}) -> {out}")


def fly_through_drivers(path: Any, config: CellConfig, streams_path: Path, *, seed: int,
                        max_cable_speed_mm_s: float, resume: bool = False,
                        report: Callable[[str], None] = print) -> tuple[Any, Any]:
    """Fly `path` on a virtual cell in its own process through the station's drivers, in
    real time (`station.run.flying.collection.fly_cell`, as `station collect --flying
    --sim`), into `streams_path`: from its start or, with `resume`, from the move the
    stored joints end in; a stored flight that is complete is not flown again. Returns
    what was flown and the virtual cell (stopped, its truth kept; None when nothing
    flew)."""
    before, pieces = 0.0, 0
    if resume:
        stored = _stored_flight(streams_path, path)
        before, pieces = stored_robot_time_s(stored), len(stored.pieces)
        if stored.complete:  # killed after its flight (identifying): nothing left to fly
            report(f"flying: the stored flight is complete ({before:.1f} s of robot time)")
            return Flown(0.0, before, max(pieces - 1, 0)), None
    flight = fly_cell(config, path, streams_path, sim=True, seed=seed,
                      max_cable_speed_mm_s=max_cable_speed_mm_s, resume=resume, report=report)
    this_time = flight.collected.robot_time_s
    return Flown(this_time, before + this_time, pieces), flight.cell


def stored_robot_time_s(stored: Any) -> float:
    """The robot time a stored flight's pieces flew, s: each from its start to its last
    EGM sample before the next piece's start (`StoredStreams`)."""
    starts = [float(p["controller_start_s"]) for p in stored.pieces]
    t = stored.stream.time_s
    total = 0.0
    for k, start in enumerate(starts):
        end = starts[k + 1] if k + 1 < len(starts) else float("inf")
        inside = t[(t >= start) & (t < end)]
        if inside.size:
            total += float(inside[-1]) - start
    return total


class _open:
    """The devices (and the virtual cell, or None) a flying collection runs on."""

    def __init__(self, config: CellConfig, sim: bool, seed: int) -> None:
        self.config, self.sim, self.seed = config, sim, seed
        self.devices: Any = None
        self.cell: Any = None

    def __enter__(self) -> tuple[Any, Any]:
        try:
            if self.sim:
                settings = dataclasses.replace(
                    sim_settings(self.config, seed=self.seed, time_scale=1.0),
                    flight=draw_timing(self.seed, self.config.sim.egm_rate_hz))
                self.cell, self.devices = open_sim(self.config, settings)
            else:
                self.devices = open_devices(self.config)
        except DeviceError as exc:
            self.__exit__()
            raise StationError(f"the cell's devices: {exc}") from None
        return self.devices, self.cell

    def __exit__(self, *exc: object) -> None:
        if self.devices is not None:
            self.devices.close()
        if self.cell is not None:
            self.cell.stop()
