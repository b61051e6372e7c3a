"""`station collect --flying SECONDS --out F.h5`: a flying collection through the devices.

Plan the flying path for the cell (`station.plan.flying`), open the cell's devices (a
real cell's, or with --sim a virtual cell whose fakes move and stream in real time with
a flight's timing: `SimSettings.flight`), fly it (`station.collect.flying`) and store both
raw streams with their clocks in F.h5 (`station.session.streams`); `station identify
F.h5` then identifies it. The virtual cell runs at time scale 1 here: its EGM streams at
250 Hz of wall time, so a faster cell would see the robot move between samples.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from station.config.cell import CellConfig
from station.errors import StationError

SIM_MOVE_POLL_S = 0.02


@dataclass(frozen=True)
class FlyingCollectRequest:
    cell: CellConfig
    seconds: float
    sim_seed: int | None = None  # --sim: the virtual cell's seed (None: [sim] seed)
    sim: bool = False
    max_cable_speed_mm_s: float | None = None  # None: the plan's default


def collect_flying_cell(request: FlyingCollectRequest, out: Path, *,
                        report: Callable[[str], None] = print) -> dict[str, Any]:
    """Plan, open, fly, store (module docstring); returns what was stored and, on the
    virtual cell, its timing truth (not in the file)."""
    from station.collect.flying import collect_flying
    from station.plan.flying import DEFAULT_MAX_CABLE_SPEED_MM_S, make_flying_plan
    from station.run.flight import plan_json
    from station.session.streams import StreamWriter

    config = request.cell
    seed = config.sim.seed if request.sim_seed is None else int(request.sim_seed)
    max_speed = request.max_cable_speed_mm_s or DEFAULT_MAX_CABLE_SPEED_MM_S
    plan = make_flying_plan(config.plan_settings(n=120, seed=seed), request.seconds, max_speed)
    report(f"plan: flying path through {plan.n_waypoints} D-optimal poses, "
           f"{plan.path.duration_s:.1f} s (approach {plan.approach_s:.1f} s), cable up to "
           f"{plan.check.max_cable_speed_mm_s:.0f} mm/s (limit {max_speed:g})")
    truth: dict[str, Any] | None = None
    with _open(config, request.sim, seed) as (devices, cell):
        writer = StreamWriter.create(out, config.to_json(), plan_json(plan.path, max_speed))
        complete = False
        try:
            collected = collect_flying(plan.path, devices, writer,
                                       move_timeout_s=config.collect.move_timeout_s,
                                       report=report)
            complete = True
        finally:
            writer.close(complete=complete)
        if cell is not None:
            flight = cell.settings.flight
            # the controller's clock is the epoch clock plus the flight's offset; the host
            # stamps readings with its monotonic clock, midway through each bus transaction
            epoch_minus_monotonic_ms = (time.time() - time.monotonic()) * 1e3
            truth = {"offset_ms": flight.offset_ms, "lag_ms": flight.lag_ms,
                     "epoch_minus_monotonic_ms": epoch_minus_monotonic_ms}
    report(f"collect: flying {collected.robot_time_s:.1f} s, {collected.readings} readings "
           f"({collected.readings / max(collected.robot_time_s, 1e-9):.0f}/s, "
           f"{collected.failed_reads} failed), {collected.egm_samples} EGM samples "
           f"(clock: {collected.egm_clock}) -> {out}")
    if truth is not None:
        report(f"virtual cell: the controller's clock runs {truth['offset_ms']:.3f} ms off the "
               f"epoch clock, the drawstring lags {truth['lag_ms']:.3f} ms (its truth: not in "
               f"{out.name})")
    return {"collected": dataclasses.asdict(collected), "truth": truth,
            "n_waypoints": plan.n_waypoints, "path_s": plan.path.duration_s}


class _open:
    """The devices (and the virtual cell, or None) a flying collection runs on."""

    def __init__(self, config: CellConfig, sim: bool, seed: int) -> None:
        self.config, self.sim, self.seed = config, sim, seed
        self.devices: Any = None
        self.cell: Any = None

    def __enter__(self) -> tuple[Any, Any]:
        from drivers.errors import DeviceError

        try:
            if self.sim:
                from station.run.sim_cell import open_sim, sim_settings
                from station.sim.flight_timing import draw_timing

                settings = dataclasses.replace(
                    sim_settings(self.config, seed=self.seed, time_scale=1.0),
                    flight=draw_timing(self.seed, self.config.sim.egm_rate_hz))
                # the fakes share this process: StationMove polled every 5 ms would take
                # the interpreter from the indicator's replies (a real controller is
                # another machine); a move then ends up to SIM_MOVE_POLL_S later
                config = dataclasses.replace(self.config, rws=dataclasses.replace(
                    self.config.rws, poll_s=max(self.config.rws.poll_s, SIM_MOVE_POLL_S)))
                self.cell, self.devices = open_sim(config, settings)
            else:
                from station.run.devices import open_devices

                self.devices = open_devices(self.config)
        except DeviceError as exc:
            raise StationError(f"the cell's devices: {exc}") from None
        return self.devices, self.cell

    def __exit__(self, *exc: object) -> None:
        if self.devices is not None:
            self.devices.close()
        if self.cell is not None:
            self.cell.stop()
