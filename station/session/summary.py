"""What `station info` shows about a session: a JSON-ready dict and its text rendering."""

from __future__ import annotations

import datetime as dt
import math
from typing import Any

import numpy as np

from station.session.audit import skipped_poses
from station.session.reader import Session
from station.session.schema import PoseFlag


def _iso(t_s: float) -> str:
    return (
        dt.datetime.fromtimestamp(t_s, dt.UTC)
        .isoformat(timespec="milliseconds")
        .replace("+00:00", "Z")
    )


def _range(values: np.ndarray) -> list[float] | None:
    finite = values[np.isfinite(values)]
    return [float(finite.min()), float(finite.max())] if finite.size else None


def summarize(session: Session) -> dict[str, Any]:
    """Identity, counts, completeness, time span, length and joint ranges (mm/deg/s)."""
    p = session.poses
    n = len(p)
    times = np.concatenate([p.t_start_s, p.t_end_s]) if n else np.empty(0)
    times = times[np.isfinite(times)]
    span: dict[str, Any] = {"start_utc": None, "end_utc": None, "duration_s": None}
    if times.size:
        span = {
            "start_utc": _iso(float(times.min())),
            "end_utc": _iso(float(times.max())),
            "duration_s": float(times.max() - times.min()),
        }
    flag_counts = {
        flag.name: int(np.count_nonzero(p.flags & flag.value))
        for flag in PoseFlag
        if flag.value and flag.name
    }
    return {
        "path": session.path,
        "purpose": str((session.config or {}).get("purpose") or "calibration")
        if isinstance(session.config, dict) else "calibration",
        "format_version": session.version,
        "created": session.created,
        "completed": session.attributes.get("completed", "") or None,
        "station_version": session.station_version,
        "complete": session.complete,
        "left_open": session.left_open,
        "short": session.short,
        "identity": session.identity,
        "plan_poses": int(session.plan_joints_deg.shape[0]),
        "poses": n,
        "missing_plan_poses": len(session.missing_plan_indices),
        "raw_samples": len(session.raw),
        "events": len(session.events),
        "time_span": span,
        "length_range_mm": _range(p.length_mm),
        "joint_ranges_deg": [_range(p.joints_deg[:, j]) for j in range(6)] if n else [None] * 6,
        "cartesian_poses": int(np.count_nonzero(np.all(np.isfinite(p.cartesian_mm), axis=1))),
        "flags": {name: count for name, count in flag_counts.items() if count},
        "skipped": [
            {"time_utc": _iso(s.event.time_s), "plan_index": s.plan_index, "reason": s.reason,
             "collected_later": s.collected_later}
            for s in skipped_poses(session)
        ],
        "reference_visits": _reference_visits(session),
    }


def _reference_visits(session: Session) -> dict[str, Any]:
    """Rows, times and lengths of the reference-pose visits (flag REFERENCE), and their
    spread: the cable-zero drift the identification fits (with the noise)."""
    p = session.poses
    rows = np.flatnonzero(p.flags & PoseFlag.REFERENCE)
    lengths = p.length_mm[rows]
    return {
        "n": int(rows.size),
        "rows": [int(r) for r in rows],
        "time_s": [float(t) if math.isfinite(t) else None for t in p.t_start_s[rows]],
        "length_mm": [float(v) for v in lengths],
        "spread_mm": float(np.ptp(lengths)) if rows.size else None,
    }


def _fmt(x: float) -> str:
    return f"{x:.3f}".rstrip("0").rstrip(".") if math.isfinite(x) else "nan"


def render(summary: dict[str, Any]) -> str:
    """The summary as aligned text lines for a terminal."""
    ident = summary["identity"]
    robot, sensor, indicator = ident["robot"], ident["sensor"], ident["indicator"]

    def val(text: str) -> str:
        return text if text else "-"

    status = "complete" if summary["complete"] else "INCOMPLETE (can be resumed)"
    if summary["short"]:
        status += "; the file ends early (full disk?), committed poses verified"
    if summary["left_open"]:
        status += "; a writer has it open or was killed with it open"
    if summary["completed"]:
        status += f", closed {summary['completed']}"
    lines = [
        f"session    {summary['path']}",
        f"format     station-session v{summary['format_version']}, created {summary['created']}"
        f" by station {summary['station_version']}",
        f"status     {status}",
        f"purpose    {summary.get('purpose', 'calibration')}",
        f"robot      {val(robot['model'])}, serial {val(robot['serial'])}, controller "
        f"{val(robot['controller'])}, RobotWare {val(robot['robotware'])}",
        f"sensor     {val(sensor['model'])}, serial {val(sensor['serial'])}",
        f"indicator  {val(indicator['model'])}, serial {val(indicator['serial'])}",
        f"operator   {val(ident['operator'])}",
        f"poses      {summary['poses']} of {summary['plan_poses']} planned "
        f"({summary['missing_plan_poses']} missing), {summary['raw_samples']} raw samples, "
        f"{summary['events']} events",
    ]
    span = summary["time_span"]
    if span["start_utc"]:
        lines.append(
            f"time span  {span['start_utc']} .. {span['end_utc']} ({_fmt(span['duration_s'])} s)"
        )
    else:
        lines.append("time span  unknown (no timestamps)")
    length = summary["length_range_mm"]
    lines.append(
        f"length     {_fmt(length[0])} .. {_fmt(length[1])} mm" if length else "length     -"
    )
    lines.append(
        f"cartesian  controller position for {summary['cartesian_poses']} of "
        f"{summary['poses']} poses"
    )
    for j, rng in enumerate(summary["joint_ranges_deg"], start=1):
        label = "joints" if j == 1 else ""
        text = f"{_fmt(rng[0])} .. {_fmt(rng[1])} deg" if rng else "-"
        lines.append(f"{label:<10} q{j} {text}")
    flags = ", ".join(f"{name} {count}" for name, count in summary["flags"].items()) or "none"
    lines.append(f"flags      {flags}")
    skipped = summary.get("skipped") or []
    missing = [s for s in skipped if not s["collected_later"]]
    lines.append(f"skipped    {len(missing)} given up" + (
        f", {len(skipped) - len(missing)} skipped then collected after a resume"
        if len(skipped) > len(missing) else ""))
    for s in skipped:
        where = "?" if s["plan_index"] is None else str(s["plan_index"])
        state = "collected later" if s["collected_later"] else "given up"
        lines.append(f"           plan pose {where} ({state}) {s['time_utc']}: {s['reason']}")
    visits = summary.get("reference_visits") or {"n": 0}
    if visits["n"]:
        lengths = visits["length_mm"]
        lines.append(f"reference  {visits['n']} visits of the reference pose, rows "
                     f"{_rows_text(visits['rows'])}; length {_fmt(lengths[0])} mm first, "
                     f"{_fmt(lengths[-1])} mm last, spread {_fmt(visits['spread_mm'])} mm")
    else:
        lines.append("reference  no reference-pose visits (drift cannot be estimated)")
    return "\n".join(lines)


def _rows_text(rows: list[int], limit: int = 12) -> str:
    text = ",".join(str(r) for r in rows[:limit])
    return text + (f",... ({len(rows) - limit} more)" if len(rows) > limit else "")
