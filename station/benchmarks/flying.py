"""Flying against stop-and-go collections: robot time against the aligned 3D hook error.

For each cell configuration (fixtures/cells/sim.toml, sim-real.toml) and seed:
stop-and-go `station run --sim` with N poses (`run.pipeline.run_pipeline`; robot time the
plan's estimate, `collection.robot_time_s`) and flying `station run --sim --flying S`
(`run.flying.run_flying`; robot time the path's), each checked against the cell's truth
on the same fresh poses (the aligned 3D hook error of the cartesian calibration). On the
first configuration, also: the flying run with the clock offset left unidentified
(`--clock-offset none`), and the flying run at several joint speed fractions (the cable's
speed, its fit residual by cable-speed band: sampling jitter adds s_j * dL/dt to each
reading's error). Figures, not pass/fail (issue 26's acceptance is read off them).
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

from station.benchmarks.reports import number
from station.config.cell import FIXTURES_DIR, CellConfig, load_config
from station.errors import StationError
from station.run.collection import SimRequest
from station.run.flying.pipeline import FlyingRequest, run_flying
from station.run.pipeline import PipelineRequest, run_pipeline

CONFIGS = (str(FIXTURES_DIR / "cells" / "sim.toml"), str(FIXTURES_DIR / "cells" / "sim-real.toml"))
STOP_AND_GO_POSES = (30, 60, 120)
FLYING_S = (15.0, 30.0, 45.0, 60.0, 120.0)
OFFSET_NONE_S = 60.0
VALIDATE_S = 60.0  # the flight validated (issue 26: compensated validation <= 0.01 mm)
VALIDATE_POSES = 30
SPEED_FRACTIONS = (0.12, 0.18)  # the cell's own is 0.24; 0.36 takes the cable past 1000 mm/s


def stop_and_go(config: CellConfig, seed: int, n: int, out: Path, *, cv_folds: int = 0,
                truth_poses: int = 300) -> dict[str, Any]:
    """One stop-and-go run of n poses: its robot time and aligned 3D error (cartesian)."""
    request = PipelineRequest(cell=config, sim=SimRequest(seed=seed, time_scale=0.01),
                              n_poses=n, cv_folds=cv_folds, truth_poses=truth_poses)
    result = run_pipeline(request, out, report=lambda _: None)
    position = result.truth["cartesian"]["position_3d_mm"]
    return {"mode": "stop-and-go", "size": n, "seed": seed,
            "robot_time_s": result.summary["collection"]["robot_time_s"],
            "aligned_3d_mm": position["calibrated"]["rmse_mm"]}


def flying(config: CellConfig, seed: int, seconds: float, out: Path, *, cv_folds: int = 0,
           truth_poses: int = 300, identify_offset: bool = True,
           speed_fraction: float | None = None, validate_poses: int = 0) -> dict[str, Any]:
    """One flying run: robot time, aligned 3D error, timing found and true, the cable's
    speed, the fit's residual RMS by cable-speed band (`run.flying.residual_by_speed`) and,
    with validate_poses, the validation run's RMSEs (cable length, mm)."""
    summary = run_flying(FlyingRequest(config, seconds, seed=seed, cv_folds=cv_folds,
                                       truth_poses=truth_poses, identify_offset=identify_offset,
                                       speed_fraction=speed_fraction, time_scale=0.01,
                                       validate_poses=validate_poses, in_process=True),
                         out, report=lambda _: None)
    timing, truth = summary["timing"], summary["truth"]["timing"]
    bands = summary.get("residual_by_speed") or {}
    validation = summary.get("validation") or {}
    return {"mode": "flying", "size": seconds, "seed": seed,
            "validation_compensated_mm": validation.get("compensated"),
            "validation_uncompensated_mm": validation.get("uncompensated"),
            "robot_time_s": summary["collection"]["robot_time_s"],
            "aligned_3d_mm": summary["truth_check"]["cartesian"]["position_3d_mm"]
            ["calibrated"]["rmse_mm"],
            "offset_ms": timing["offset_ms"], "offset_sigma_ms": timing["offset_sigma_ms"],
            "true_offset_ms": truth["offset_ms"], "lag_ms": timing["lag_ms"],
            "true_lag_ms": truth["lag_ms"], "readings_used": timing["readings_used"],
            "readings_dropped": timing["readings_dropped"],
            "max_cable_speed_mm_s": summary["collection"]["path_check"]["max_cable_speed_mm_s"],
            "identify_offset": identify_offset, "speed_fraction": speed_fraction,
            "residual_by_speed": bands,
            "n_waypoints": summary["collection"]["n_waypoints"],
            "in_sample_rmse_mm": summary["in_sample_rmse_mm"]}


def run_flying_bench(seeds: tuple[int, ...], configs: tuple[str, ...] = CONFIGS, *,
                     poses: tuple[int, ...] = STOP_AND_GO_POSES,
                     flights_s: tuple[float, ...] = FLYING_S,
                     speed_fractions: tuple[float, ...] = SPEED_FRACTIONS,
                     cv_folds: int = 0, truth_poses: int = 300,
                     log: Callable[[str], None] = print) -> dict[str, Any]:
    """Every configuration, seed and size (module docstring)."""
    doc: dict[str, Any] = {"seeds": list(seeds), "cells": {}}
    with tempfile.TemporaryDirectory(prefix="bench-flying-") as tmp:
        for k, path in enumerate(configs):
            config = load_config(path)
            name = Path(path).name
            rows: list[dict[str, Any]] = []
            for seed in seeds:
                for n in poses:
                    log(f"{name} seed {seed}: stop-and-go {n} poses ...")
                    rows.append(stop_and_go(config, seed, n, Path(tmp) / f"s{k}-{seed}-{n}",
                                            cv_folds=cv_folds, truth_poses=truth_poses))
                for s in flights_s:
                    log(f"{name} seed {seed}: flying {s:g} s ...")
                    rows.append(flying(config, seed, s, Path(tmp) / f"f{k}-{seed}-{s:g}",
                                       cv_folds=cv_folds, truth_poses=truth_poses,
                                       validate_poses=VALIDATE_POSES if s == VALIDATE_S else 0))
                if k == 0:
                    log(f"{name} seed {seed}: flying {OFFSET_NONE_S:g} s, offset held ...")
                    rows.append(flying(config, seed, OFFSET_NONE_S,
                                       Path(tmp) / f"n{k}-{seed}", cv_folds=cv_folds,
                                       truth_poses=truth_poses, identify_offset=False))
                    for fraction in speed_fractions if seed == seeds[0] else ():
                        log(f"{name} seed {seed}: flying {OFFSET_NONE_S:g} s at speed "
                            f"fraction {fraction:g} ...")
                        try:
                            rows.append(flying(config, seed, OFFSET_NONE_S,
                                               Path(tmp) / f"v{k}-{seed}-{fraction:g}",
                                               cv_folds=cv_folds, truth_poses=truth_poses,
                                               speed_fraction=fraction))
                        except StationError as exc:  # the plan refused: the cable too fast
                            rows.append({"mode": "flying", "size": OFFSET_NONE_S, "seed": seed,
                                         "identify_offset": True, "speed_fraction": fraction,
                                         "refused": str(exc)})
            doc["cells"][name] = rows
    return doc


def _label(row: dict[str, Any]) -> str:
    if row["mode"] == "stop-and-go":
        return f"stop-and-go {row['size']} poses"
    text = f"flying {row['size']:g} s"
    if not row["identify_offset"]:
        text += ", offset held at 0"
    if row["speed_fraction"] is not None:
        text += f", speed fraction {row['speed_fraction']:g}"
    return text


def format_markdown(doc: dict[str, Any]) -> str:
    lines = [f"# Flying against stop-and-go collections (seeds {doc['seeds']})", ""]
    for name, rows in doc["cells"].items():
        reference = {r["seed"]: r["aligned_3d_mm"] for r in rows
                     if r["mode"] == "stop-and-go" and r["size"] == 120}
        refused = [r for r in rows if "refused" in r]
        rows = [r for r in rows if "refused" not in r]
        lines += [f"## {name}", "",
                  "| seed | collection | robot time s | aligned 3D mm | / stop-and-go 120 | "
                  "offset ms found (sigma) / true | lag ms found / true | readings used / "
                  "dropped | max cable mm/s | validation compensated mm |",
                  "|---|---|---|---|---|---|---|---|---|---|"]
        for r in rows:
            ratio = (r["aligned_3d_mm"] / reference[r["seed"]]) if r["seed"] in reference else None
            timing = cable = readings = lag = "-"
            if r["mode"] == "flying":
                sigma = number(r["offset_sigma_ms"], 3)
                timing = f"{r['offset_ms']:.3f} ({sigma}) / {r['true_offset_ms']:.3f}"
                lag = f"{r['lag_ms']:.3f} / {r['true_lag_ms']:.3f}"
                readings = f"{r['readings_used']} / {r['readings_dropped']}"
                cable = f"{r['max_cable_speed_mm_s']:.0f}"
            lines.append(f"| {r['seed']} | {_label(r)} | {r['robot_time_s']:.1f} | "
                         f"{r['aligned_3d_mm']:.4f} | {number(ratio, 2)} | {timing} | {lag} | "
                         f"{readings} | {cable} | {number(r.get('validation_compensated_mm'))} |")
        lines += ["", *time_to_accuracy_lines(rows)]
        banded = [r for r in rows if r.get("residual_by_speed")]
        if banded:
            bands = list(banded[0]["residual_by_speed"])
            lines += ["", "Fit residual RMS (mm) by cable-speed band (mm/s):", "",
                      "| seed | collection | " + " | ".join(bands) + " |",
                      "|---|---|" + "---|" * len(bands)]
            for r in banded:
                values = [number(r["residual_by_speed"].get(b)) for b in bands]
                lines.append(f"| {r['seed']} | {_label(r)} | " + " | ".join(values) + " |")
        lines += [""] + [f"Seed {r['seed']}, {_label(r)}: refused ({r['refused']})"
                         for r in refused]
        lines.append("")
    return "\n".join(lines)


def time_to_accuracy(rows: list[dict[str, Any]]) -> dict[int, dict[str, Any]]:
    """Per seed: the 120-pose stop-and-go run's robot time and error, and the shortest
    flight (offset identified, the cell's speed) whose aligned 3D error is no larger."""
    out: dict[int, dict[str, Any]] = {}
    for ref in (r for r in rows if r["mode"] == "stop-and-go" and r["size"] == 120):
        flights = sorted((r for r in rows if r["mode"] == "flying" and r["seed"] == ref["seed"]
                          and r.get("identify_offset") and r.get("speed_fraction") is None
                          and "refused" not in r), key=lambda r: r["robot_time_s"])
        reached = next((r for r in flights if r["aligned_3d_mm"] <= ref["aligned_3d_mm"]), None)
        out[ref["seed"]] = {"stop_and_go_robot_time_s": ref["robot_time_s"],
                            "stop_and_go_aligned_3d_mm": ref["aligned_3d_mm"],
                            "flight_s": None if reached is None else reached["size"],
                            "robot_time_s": None if reached is None else reached["robot_time_s"],
                            "aligned_3d_mm": None if reached is None
                            else reached["aligned_3d_mm"]}
    return out


def time_to_accuracy_lines(rows: list[dict[str, Any]]) -> list[str]:
    found = time_to_accuracy(rows)
    if not found:
        return []
    lines = ["Robot time to the 120-pose stop-and-go accuracy (the shortest flight measured "
             "that reaches it):", "",
             "| seed | stop-and-go 120: robot time s, aligned 3D mm | flight | robot time s | "
             "aligned 3D mm |", "|---|---|---|---|---|"]
    for seed, f in found.items():
        flight = "none measured" if f["flight_s"] is None else f"{f['flight_s']:g} s"
        robot = "-" if f["robot_time_s"] is None else f"{f['robot_time_s']:.1f}"
        lines.append(f"| {seed} | {f['stop_and_go_robot_time_s']:.1f}, "
                     f"{f['stop_and_go_aligned_3d_mm']:.4f} | {flight} | {robot} | "
                     f"{number(f['aligned_3d_mm'])} |")
    return lines
