"""`python -m drivers.abb.rws`: run a fake RWS controller for manual probing.

    python -m drivers.abb.rws --dialect rw6 --port 8080
    station read-joints --rws http://127.0.0.1:8080 --json

The robot is a stand-in: it holds the joints of the last StationMove request (moving at
--speed-deg-s on the largest axis) and reports a fixed flange position, because drivers
have no kinematics. The virtual cell (station.sim) drives the fake with real values.
"""

from __future__ import annotations

import argparse
import logging
import sys
import threading
import time
from collections.abc import Sequence

from drivers.abb.rws.fake import FakeController, Pendant
from drivers.abb.rws.fake_faults import PENDANT_ANSWERS


def main(argv: Sequence[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m drivers.abb.rws", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--dialect", choices=["rw6", "rw7"], default="rw6")
    parser.add_argument("--host", default="127.0.0.1")
    parser.add_argument("--port", type=int, default=0, help="TCP port (default: any free)")
    parser.add_argument("--user", help="default: the RobotWare default user")
    parser.add_argument("--password", help="default: robotics")
    parser.add_argument("--speed-deg-s", type=float, default=30.0, help="joint speed (30)")
    parser.add_argument("--mode", choices=["AUTO", "MANR", "MANF"], default="AUTO",
                        help="operating mode (manual modes want RMMP for writes)")
    parser.add_argument("--pendant", choices=PENDANT_ANSWERS, default="grant",
                        help="what the FlexPendant's operator does with an RMMP request")
    parser.add_argument("--pendant-after-s", type=float, default=2.0,
                        help="how long the operator takes to answer (2 s)")
    parser.add_argument("--verbose", "-v", action="store_true", help="log every request")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.DEBUG if args.verbose else logging.INFO,
                        format="%(levelname)s %(name)s: %(message)s", stream=sys.stderr)
    lock = threading.Lock()
    joints = [0.0, 0.0, 0.0, 0.0, 30.0, 0.0]

    def state() -> tuple[list[float], list[float]]:
        with lock:
            return list(joints), [374.0, 0.0, 630.0]

    def move(target: Sequence[float]) -> None:
        with lock:
            distance = max(abs(a - b) for a, b in zip(joints, target, strict=True))
        time.sleep(distance / max(args.speed_deg_s, 1e-3))
        with lock:
            joints[:] = [float(v) for v in target]

    fake = FakeController(args.dialect, state, move, user=args.user, password=args.password,
                          host=args.host, port=args.port,
                          pendant=Pendant(args.pendant, args.pendant_after_s))
    fake.set_operation_mode(args.mode)
    with fake:
        print(f"fake {args.dialect} controller at {fake.url} (user {fake.user!r})", flush=True)
        if fake.ca_file:
            print(f"CA certificate: {fake.ca_file}", flush=True)
        try:
            while True:
                time.sleep(3600)
        except KeyboardInterrupt:
            pass
    return 0


if __name__ == "__main__":
    sys.exit(main())
