"""Indicator read latency and rate over a real pty, the fake indicator in its own process.

Cases: the generic-float32 map as shipped (115200 baud, so the client keeps the 1.75 ms RTU
silent interval between frames), the same without that gap (what the pty and pymodbus
cost alone), and with 10 % faulty replies (crc=0.05,drop=0.05; timeout 0.05 s). A pty has
no baud rate, so the line time a real RS485 wire adds is computed beside the measurements.

BENCH_INDICATOR_READS sets the number of reads per case (default 2000).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import time

from drivers.indicator import GENERIC_FLOAT32, IndicatorClient
from drivers.indicator.client import inter_frame_gap_s
from station.benchmarks.inputs import ROOT, env_number
from station.benchmarks.measure import percentile


def _run_case(label: str, reads: int, faults: str = "", **client_kwargs: float) -> None:
    cmd = [sys.executable, "-m", "drivers.indicator", "--length-mm", "1234.5",
           "--faults", faults, "--seed", "1"]
    proc = subprocess.Popen(cmd, cwd=ROOT, stdout=subprocess.PIPE, text=True)
    try:
        assert proc.stdout is not None
        port = proc.stdout.readline().strip()
        if not port:
            raise SystemExit(f"bench_indicator: fake indicator did not start ({label})")
        with IndicatorClient(port, GENERIC_FLOAT32, **client_kwargs) as client:
            latencies: list[float] = []
            t0 = time.perf_counter()
            for _ in range(reads):
                start = time.perf_counter()
                value = client.read_length_mm()
                latencies.append(time.perf_counter() - start)
                if value != 1234.5:
                    raise SystemExit(f"bench_indicator: wrong value {value} ({label})")
            elapsed = time.perf_counter() - t0
            stats = client.stats
    finally:
        proc.terminate()
        proc.wait(10)
    latencies.sort()
    print(f"{label:<34} median {statistics.median(latencies) * 1e3:6.2f} ms   "
          f"p95 {percentile(latencies, 0.95) * 1e3:6.2f} ms   "
          f"max {latencies[-1] * 1e3:7.2f} ms   {reads / elapsed:7.0f} reads/s")
    if stats.faults:
        print(f"{'':<34} faults: {stats.crc_errors} bad CRC, {stats.timeouts} timeouts, "
              f"{stats.exceptions} exceptions; {stats.retries} retries, {stats.failures} failed")


def _line_time_ms(baudrate: int, bits_per_char: int = 10) -> float:
    """Wire time of one float32 read on a real line: 8-byte request, 9-byte reply, 2 gaps."""
    chars = 8 + 9
    return (chars * bits_per_char / baudrate + 2 * inter_frame_gap_s(baudrate)) * 1e3


def main() -> None:
    reads = env_number("BENCH_INDICATOR_READS", "2000", int)
    print(f"{reads} reads per case, generic-float32 map, client and fake in separate processes")
    _run_case("as shipped (1.75 ms RTU gap)", reads, timeout_s=0.5)
    _run_case("no RTU gap (pty + pymodbus only)", reads, timeout_s=0.5, inter_frame_s=0.0)
    _run_case("10% faulty (crc=0.05,drop=0.05)", reads, faults="crc=0.05,drop=0.05",
              timeout_s=0.05, drain_s=0.02, retries=5)
    for baud in (9600, 19200, 115200):
        line_ms = _line_time_ms(baud)
        print(f"real RS485 at {baud:>6} baud adds {line_ms:5.1f} ms per read "
              f"(at most {1e3 / line_ms:4.0f} reads/s before the device's own reply time)")
