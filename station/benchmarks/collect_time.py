"""Acquisition on the virtual cell: where each pose's time goes, and the station's overhead.

Collects BENCH_COLLECT_POSES poses (default 40) of a D-optimal plan on the virtual cell
(in this process, over the real transports: pty, HTTP, UDP) at BENCH_COLLECT_TIME_SCALE
(default 0.1), into a temporary session. Per pose:

  motion     the simulated move (from the cell's motion log)
  handshake  move_to() time beyond the motion (StationMove over RWS: writes and polling)
  settle     waiting for stable readings (the configured window, plus the ring-down)
  sample     taking the configured samples
  overhead   everything else: events, checks, the HDF5 write and flush
  station overhead = handshake + overhead (all but the windows and the motion); target < 50 ms
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path

from station.benchmarks.inputs import SIM_CONFIG, env_number
from station.benchmarks.measure import percentile
from station.config.cell import load_config
from station.plan.design import make_plan
from station.run.collection import CollectRequest, SimRequest, collect_session


def _ms(values: list[float]) -> str:
    mean = 1e3 * statistics.fmean(values)
    p95 = 1e3 * percentile(sorted(values), 0.95)
    return f"mean {mean:7.2f}  p95 {p95:7.2f}  max {1e3 * max(values):7.2f}"


def main() -> None:
    n = env_number("BENCH_COLLECT_POSES", "40", int)
    time_scale = env_number("BENCH_COLLECT_TIME_SCALE", "0.1", float)
    config = load_config(SIM_CONFIG)
    collect = config.collect_settings().time_scaled(time_scale)
    plan = make_plan(config.plan_settings(n=max(n, 30), seed=1), compare_random=False)
    joints = plan.joints_deg[:n]
    with tempfile.TemporaryDirectory() as tmp:  # the run layer, as station collect --sim
        outcome = collect_session(
            CollectRequest(cell=config, plan_joints_deg=joints,
                           sim=SimRequest(seed=1, time_scale=time_scale)), Path(tmp) / "b.h5")
    summary, cell = outcome.summary, outcome.cell
    moves = cell.moves()  # the cell ran in its own process: its motion log, kept at its stop
    motion = [m.end_s - m.start_s for m in moves]
    timings = summary.timings
    if len(motion) != len(timings):
        print(f"bench_collect: {len(motion)} moves for {len(timings)} poses (retries); "
              f"figures are approximate")
    handshake = [max(0.0, t.move_s - mo) for t, mo in zip(timings, motion, strict=False)]
    overhead = [t.overhead_s for t in timings]
    station = [h + o for h, o in zip(handshake, overhead, strict=False)]
    print(f"bench_collect: {len(timings)} poses on the virtual cell, time scale {time_scale:g}, "
          f"{collect.n_samples} samples, joints from {config.joint_source}, "
          f"{summary.rejected} rejected attempts, {summary.elapsed_s:.1f} s")
    print(f"  pose total      {_ms([t.total_s for t in timings])} ms")
    print(f"  motion          {_ms(motion)} ms")
    print(f"  handshake       {_ms(handshake)} ms")
    print(f"  settle          {_ms([t.settle_s for t in timings])} ms")
    print(f"  sample          {_ms([t.sample_s for t in timings])} ms")
    print(f"  overhead        {_ms(overhead)} ms")
    print(f"  station overhead per pose (handshake + overhead): {_ms(station)} ms "
          f"(target < 50 ms: {'ok' if statistics.fmean(station) < 0.05 else 'OVER'})")
    reads = collect.n_samples / statistics.fmean([t.sample_s for t in timings])
    print(f"  sampling rate   {reads:.0f} paired readings/s "
          f"(indicator over pty + {config.joint_source})")
