"""What `station info` tells of a flight (DIR/flying.h5, `station.session.streams`): its
format, when it was made, whether it is complete, how long the joints stream covers, how
many joint samples and cable readings it holds, and their ranges (mm, deg, s)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import h5py
import numpy as np

from station.session.streams import FORMAT, read_streams


def summarize_flight(path: str | Path) -> dict[str, Any]:
    """The flight at `path` as a JSON-ready mapping (module docstring)."""
    stored = read_streams(path)
    with h5py.File(path, "r") as f:
        version, created = int(f.attrs.get("version", 0)), str(f.attrs.get("created", ""))
    t, q = stored.stream.time_s, stored.stream.joints_deg
    rt, length = stored.readings.time_s, stored.readings.length_mm
    span = float(t[-1] - t[0]) if t.size > 1 else 0.0
    return {
        "kind": "flight", "format": FORMAT, "format_version": version, "created": created,
        "complete": stored.complete, "pieces": len(stored.pieces),
        "egm_clock": stored.egm_clock,
        "joints": {"n_samples": int(t.size), "span_s": span,
                   "rate_hz": (t.size - 1) / span if span > 0 else None,
                   "range_deg": [[float(a), float(b)] for a, b in
                                 zip(np.min(q, axis=0), np.max(q, axis=0), strict=True)]
                   if t.size else []},
        "readings": {"n": int(rt.size),
                     "length_range_mm": [float(length.min()), float(length.max())]
                     if rt.size else None},
    }


def render_flight(summary: dict[str, Any]) -> str:
    """The flight's summary as text lines for a terminal."""
    j, r = summary["joints"], summary["readings"]
    status = "complete" if summary["complete"] else "INCOMPLETE (station run --flying "\
        "--resume restarts it)"
    rate = "" if j["rate_hz"] is None else f", {j['rate_hz']:.0f} Hz"
    lines = [
        f"format     {summary['format']} v{summary['format_version']} (a flight: raw "
        f"streams, not poses), created {summary['created']}",
        f"status     {status}; {summary['pieces']} piece(s) of the path",
        f"joints     {j['n_samples']} EGM samples over {j['span_s']:.1f} s{rate} "
        f"({summary['egm_clock']} clock)",
        f"readings   {r['n']} cable readings" + ("" if r["length_range_mm"] is None else
                                                  f", {r['length_range_mm'][0]:.3f} .. "
                                                  f"{r['length_range_mm'][1]:.3f} mm"),
    ]
    for i, (lo, hi) in enumerate(j["range_deg"], start=1):
        lines.append(f"  q{i}       {lo:9.3f} .. {hi:9.3f} deg")
    lines.append("identify it with: station identify FILE --out CAL.json")
    return "\n".join(lines)
