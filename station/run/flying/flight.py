"""Fly the virtual cell along a flying path into DIR/flying.h5, and restart a killed flight.

`station run --sim --flying` flies through the drivers
(`station.run.flying.collection.fly_through_drivers`: the virtual cell's fakes in their
own process, read over the pty, HTTP and UDP in real time, as `station collect --flying
--sim`). The in-process flight here (`fly_into`) makes the streams from the cell's truth
with EGM's and the bus's timing at any time scale, for the benchmarks' reference and fast
tests of the identification.

The in-process flight (`station.sim.flying.fly`) is delivered as a real cell's would arrive: in
blocks of `BLOCK_S` of controller time, each appended to the streams file and flushed
(`station.session.streams`) once the cell's time scale says the robot has flown it. A
killed collection therefore keeps every block stored before the kill.

A restart (`resume=True`) reads where the stored joints end, and restarts the path at the
start of the move it was in: the robot goes back to that move's first waypoint (a move
read by nobody, like the approach to the path's start), waits there `RESTART_REST_S`, then
flies the rest. The controller's clock ran on while the station was down, so the new piece
of the streams starts later than the stored one ends, and the identification fits each
piece alone (`station.model.flight_timing.stream_pieces`). The stored readings are never
touched: the restart only appends. A flight that was complete when its run was killed
(identifying, checking) is not flown again.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from station.errors import StationError
from station.model.flight_timing import JointStream, Readings
from station.plan.flying import FlyingPath
from station.session.streams import BLOCK_S, StreamWriter
from station.sim.flying import CONTROLLER_EPOCH_S, FlightTiming, fly

if TYPE_CHECKING:
    from station.sim.cell import VirtualCell

RESTART_REST_S = 2.0  # the controller time between the stored end and the restarted piece
PROGRESS_EVERY_S = 10.0  # a progress line per this much robot time


@dataclass(frozen=True)
class Flown:
    """What the flight stored: the robot time flown in this call and in all (s, the
    repeated part of a restarted move counted), and how many times the path restarted."""

    robot_time_s: float
    total_robot_time_s: float
    restarts: int


def plan_json(path: FlyingPath, max_cable_speed_mm_s: float | None) -> dict[str, Any]:
    return {"t_s": path.knot_times_s.tolist(), "waypoints_deg": path.waypoints_deg.tolist(),
            "max_cable_speed_mm_s": max_cable_speed_mm_s}


def delivery_blocks(stream: JointStream, readings: Readings, offset_ms: float
            ) -> list[tuple[float, JointStream, Readings]]:
    """(controller end time, EGM block, readings block) per `BLOCK_S` (the last block
    takes the remainder): each reading goes with the block its controller time (host + the
    cell's offset) falls in."""
    t0 = float(stream.time_s[0])
    n = max(int((stream.time_s[-1] - t0) // BLOCK_S), 1)
    egm_block = np.minimum(((stream.time_s - t0) // BLOCK_S).astype(int), n - 1)
    reading_block = np.clip(((readings.time_s + offset_ms * 1e-3 - t0) // BLOCK_S).astype(int),
                            0, n - 1)
    out = []
    for k in range(n):
        e, r = egm_block == k, reading_block == k
        end = float(stream.time_s[-1]) if k == n - 1 else t0 + (k + 1) * BLOCK_S
        out.append((end, JointStream(stream.time_s[e], stream.joints_deg[e],
                                     stream.flange_mm[e]),
                    Readings(readings.time_s[r], readings.length_mm[r])))
    return out


def restart_point(path: FlyingPath, pieces: list[dict[str, Any]], stored_until_s: float | None
                  ) -> tuple[float, float]:
    """(path time to restart at, path time the stored joints reached): the start of the
    move the stored joints end in (the path's start when nothing is stored)."""
    if stored_until_s is None or not pieces:
        return 0.0, 0.0
    last = pieces[-1]
    reached = last["path_start_s"] + stored_until_s - last["controller_start_s"]
    knots = path.knot_times_s
    move = int(np.clip(np.searchsorted(knots, reached, side="right") - 1, 0, len(knots) - 2))
    return float(knots[move]), float(min(reached, path.duration_s))


def fly_into(path: FlyingPath, cell: VirtualCell, timing: FlightTiming, streams_path: Path, *,
             config_json: dict[str, Any], seed: int, time_scale: float, resume: bool = False,
             max_cable_speed_mm_s: float | None = None,
             report: Callable[[str], None] = print) -> Flown:
    """Fly `path` (from its start, or with `resume` from where the stored flight stopped)
    into `streams_path` at `time_scale` (module docstring)."""
    if resume:
        if not streams_path.exists():
            raise StationError(f"{streams_path}: no flying collection to resume")
        writer = StreamWriter.resume(streams_path)
        if writer.plan.get("waypoints_deg") != path.waypoints_deg.tolist():
            writer.close_unchanged()
            raise StationError(f"{streams_path}: its path is not the one asked for (--flying "
                               f"and --seed as when it started, and the same cell)")
        if writer.complete:  # killed after its flight (identifying): nothing left to fly
            pieces = writer.pieces
            flown = _stored_robot_time(pieces, writer.stored_until_s)
            writer.close_unchanged()
            report(f"flying: the stored flight is complete ({flown:.1f} s of robot time)")
            return Flown(0.0, flown, max(len(pieces) - 1, 0))
    else:
        writer = StreamWriter.create(streams_path, config_json,
                                     plan_json(path, max_cable_speed_mm_s))
    try:
        pieces = writer.pieces
        start_s, reached_s = restart_point(path, pieces, writer.stored_until_s)
        done_before = _stored_robot_time(pieces, writer.stored_until_s)
        clock_s = (CONTROLLER_EPOCH_S if writer.stored_until_s is None
                   else writer.stored_until_s + RESTART_REST_S)
        if pieces:
            report(f"flying: restarting the path at {start_s:.1f} s (the move the stored "
                   f"joints end in, at {reached_s:.1f} s of {path.duration_s:.1f} s)")
        stream, readings = fly(cell, path, timing, seed=seed, start_s=start_s,
                               controller_start_s=clock_s, piece=len(pieces))
        writer.start_piece(start_s, clock_s)
        began = time.monotonic()
        next_progress = PROGRESS_EVERY_S
        for end_s, egm, block in delivery_blocks(stream, readings, timing.offset_ms):
            flown = end_s - clock_s
            wait = began + flown * time_scale - time.monotonic()
            if wait > 0:
                time.sleep(wait)
            writer.append(egm, block)
            if flown >= next_progress:
                report(f"flying: {min(start_s + flown, path.duration_s):.1f} of "
                       f"{path.duration_s:.1f} s stored")
                next_progress += PROGRESS_EVERY_S
        this_time = path.duration_s - start_s
        writer.close(complete=True)
    except BaseException:
        writer.close(complete=False)
        raise
    return Flown(this_time, done_before + this_time, len(pieces))


def _stored_robot_time(pieces: list[dict[str, Any]], stored_until_s: float | None) -> float:
    """The robot time the stored pieces flew, s."""
    following = [*pieces[1:], None][:len(pieces)]
    return sum(_piece_robot_time(p, q, stored_until_s)
               for p, q in zip(pieces, following, strict=True))


def _piece_robot_time(piece: dict[str, Any], following: dict[str, Any] | None,
                      stored_until_s: float | None) -> float:
    """The robot time a stored piece flew: to the next piece's start, or for the last one
    to the stored end."""
    end = (following["controller_start_s"] - RESTART_REST_S if following is not None
           else stored_until_s)
    return 0.0 if end is None else max(float(end) - piece["controller_start_s"], 0.0)

