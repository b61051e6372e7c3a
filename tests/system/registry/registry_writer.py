"""Writer process for the registry tests: `python registry_writer.py URL TAG N [hold]`.

Records N entries tagged TAG (detail {"tag": TAG, "k": k}), each with two files, printing
"recorded ID" after each commit. With "hold", the first entry's transaction prints "holding"
after its inserts and before its commit, then sleeps: the test SIGKILLs it there.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from station.registry import Registry, resolve


def entry(tag: str, k: int) -> dict:
    return {"kind": "certificate", "recorded_utc": "2026-12-15T08:00:00Z",
            "measured_utc": "2026-12-15T07:00:00Z", "robot_serial": f"robot-{tag}",
            "controller": "IRC5", "method": "ukf-slm", "model": "cartesian", "verdict": "PASS",
            "rmse_mm": 0.03 + k * 1e-4, "max_mm": 0.09, "threshold_mm": 0.3,
            "certificate_id": f"SC-{tag}-{k}", "calibration_digest": "0" * 64,
            "station_version": "test", "detail": {"tag": tag, "k": k}}


def files(k: int) -> list[dict]:
    return [{"name": name, "path": str(Path("/nowhere") / name), "sha256": f"{k:064x}",
             "size_bytes": 100 + k} for name in ("certificate.json", "calibration.json")]


def hold() -> None:
    print("holding", flush=True)
    time.sleep(120)


def main() -> None:
    url, tag, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
    holding = len(sys.argv) > 4 and sys.argv[4] == "hold"
    with Registry.open(resolve(url)) as registry:
        print("ready", flush=True)
        for k in range(n):
            entry_id = registry.record(entry(tag, k), files(k),
                                       on_before_commit=hold if holding and k == 0 else None)
            print(f"recorded {entry_id}", flush=True)


if __name__ == "__main__":
    main()
