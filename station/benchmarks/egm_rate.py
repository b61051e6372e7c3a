"""EGM listener at controller rate: does it keep up with 250 Hz, and what does it cost?

The fake controller (`python -m drivers.abb.egm`) runs in a subprocess, so this process
holds only the listener thread and a main thread that wakes every 50 ms to see whether the
streamer has finished and once a second reads the rate. The CPU figure is the listener
thread's own `time.thread_time()` (measured inside that thread), with the whole process's
CPU beside it as a cross-check.

BENCH_EGM_DURATION_S sets the streaming time (default 60 s); BENCH_EGM_RATE_HZ the rate
(default 250 Hz).
"""

from __future__ import annotations

import resource
import statistics
import subprocess
import sys
import time

from drivers.abb.egm import EgmListener
from station.benchmarks.inputs import ROOT, env_number
from station.benchmarks.measure import percentile


def _process_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    duration_s = env_number("BENCH_EGM_DURATION_S", "60", float)
    rate_hz = env_number("BENCH_EGM_RATE_HZ", "250", float)
    buffer_len = int(rate_hz * duration_s * 1.2) + 1000
    with EgmListener(buffer_len=buffer_len) as listener:
        cmd = [sys.executable, "-m", "drivers.abb.egm", "--port", str(listener.port),
               "--rate-hz", f"{rate_hz:g}", "--duration-s", f"{duration_s:g}"]  # fmt: skip
        proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
        first = listener.wait_sample(15.0)
        cpu_thread0 = listener.stats.thread_cpu_s
        cpu_proc0 = _process_cpu_s()
        wall0 = time.monotonic()
        rates: list[float] = []
        next_reading = wall0 + 1.5  # a full 1 s rate window after the first sample
        while proc.poll() is None:
            time.sleep(0.05)
            if time.monotonic() >= next_reading and proc.poll() is None:
                rates.append(listener.stats.rate_hz)
                next_reading += 1.0
        out, _ = proc.communicate()
        sent = int(out.split()[1])
        deadline = time.monotonic() + 5.0
        while listener.stats.received < sent and time.monotonic() < deadline:
            time.sleep(0.01)
        last = listener.latest()
        stats = listener.stats
        wall_s = time.monotonic() - wall0
        cpu_thread_s = stats.thread_cpu_s - cpu_thread0
        cpu_proc_s = _process_cpu_s() - cpu_proc0
        samples = listener.samples_since(first.time_s)
    assert last is not None
    span_s = last.time_s - first.time_s
    intervals_ms = sorted(
        1e3 * (b.time_s - a.time_s) for a, b in zip(samples, samples[1:], strict=False)
    )

    overall_hz = (stats.received - 1) / span_s if span_s > 0 else 0.0
    print(f"streamed          {duration_s:g} s at {rate_hz:g} Hz (streamer in a subprocess)")
    print(f"sent / received   {sent} / {stats.received}  (missing {sent - stats.received})")
    print(f"gaps / lost       {stats.gaps} / {stats.lost}")
    print(f"malformed         {stats.malformed}   out_of_order {stats.out_of_order}")
    if rates:
        print(
            f"rate_hz (1 s win) mean {statistics.fmean(rates):.2f}  min {min(rates):.2f}  "
            f"max {max(rates):.2f}  over {len(rates)} readings"
        )
    print(f"rate_hz (overall) {overall_hz:.2f}")
    if intervals_ms:
        print(
            f"inter-arrival ms  p50 {percentile(intervals_ms, 0.5):.3f}  "
            f"p99 {percentile(intervals_ms, 0.99):.3f}  "
            f"p99.9 {percentile(intervals_ms, 0.999):.3f}  max {intervals_ms[-1]:.3f}"
        )
    print(
        f"listener thread   {cpu_thread_s:.3f} s CPU in {wall_s:.1f} s = "
        f"{100.0 * cpu_thread_s / wall_s:.2f} % of one core"
    )
    print(
        f"whole process     {cpu_proc_s:.3f} s CPU = {100.0 * cpu_proc_s / wall_s:.2f} % "
        f"(listener + main thread polling)"
    )
    if stats.received:
        print(f"per message       {1e6 * cpu_thread_s / stats.received:.1f} us listener CPU")
