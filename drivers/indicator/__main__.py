"""Run a fake indicator until Ctrl-C: `python -m drivers.indicator [--map FILE] [--length-mm X]`.

Prints the device path (one line, flushed) so a script or a person can point
`station read-indicator --port` or the TUI at it. The length is constant, or a slow sine
around it with --amplitude-mm, so a live display visibly moves.
"""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading
import time

from drivers.errors import DeviceError
from drivers.indicator.faults import FaultSpec, FaultSpecError
from drivers.indicator.registermap import GENERIC_FLOAT32, RegisterMap


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m drivers.indicator",
                                description="Serve a fake Modbus RTU indicator on a pty.")
    p.add_argument("--map", metavar="FILE.toml", help="register map (default generic-float32)")
    p.add_argument("--length-mm", type=float, default=1000.0, help="length served (mm)")
    p.add_argument("--amplitude-mm", type=float, default=0.0, help="sine amplitude (mm)")
    p.add_argument("--period-s", type=float, default=10.0, help="sine period (s)")
    p.add_argument("--decimals", type=int, default=0, help="decimal places shown")
    p.add_argument("--faults", default="", help='e.g. "crc=0.1,drop=0.05,delay=0.02"')
    p.add_argument("--seed", type=int, default=0)
    args = p.parse_args(argv)
    from drivers.indicator.fake import FakeIndicator  # pymodbus's server: after --help

    try:
        register_map = RegisterMap.from_toml(args.map) if args.map else GENERIC_FLOAT32
        faults = FaultSpec.parse(args.faults)
        t0 = time.monotonic()

        def length_fn() -> float:
            phase = 2 * math.pi * (time.monotonic() - t0) / args.period_s
            return args.length_mm + args.amplitude_mm * math.sin(phase)

        fake = FakeIndicator(length_fn, register_map, faults, seed=args.seed,
                             decimals=args.decimals).start()
    except (DeviceError, FaultSpecError, ValueError) as exc:
        print(f"fake indicator: error: {exc}", file=sys.stderr)
        return 2
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    print(fake.device_path, flush=True)
    try:
        stop.wait()
    except KeyboardInterrupt:
        pass
    finally:
        fake.stop()
    return 0


if __name__ == "__main__":
    sys.exit(main())
