"""Robot downtime and answer times (issue 16): figures, never pass/fail.

- motion: the 120-pose plan's motion time in visiting order, in the order D-optimal chose
  the poses (today's order before the ordering), and the best tour a longer search finds
  (many seeded restarts of the same heuristic on the same clearance-checked moves);
- the collection's estimated robot time and the predicted aligned 3D error per n;
- cold wall times of whole processes (median of several runs, each a fresh interpreter):
  `station identify` (RobotCali, 10-fold CV), `station certify` and `station verify` of a
  120-pose session, the TUI's identification step, and `python -c "import numpy"` in the
  same run, for the ratios.

TODAY holds the figures measured on this machine before issue 16 (commit c87d305, the
same commands), for the side-by-side table.
"""

from __future__ import annotations

import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from station.benchmarks.inputs import DEFAULT_DATA, ROOT
from station.benchmarks.robust import collect_sim, fresh_poses, identify, truth_figures
from station.config.cell import load_config
from station.identify.prior import GeometrySigma
from station.plan.clearance import check_moves
from station.plan.design import (
    FORBIDDEN_MOVE_S,
    estimate_robot_time,
    make_plan,
    motion_profile,
)
from station.plan.order import order_tour, path_cost
from station.plan.uncertainty import (
    length_sigma_mm,
    predicted_position_sigma_mm,
    readout_sigma_mm,
    workspace_poses,
)
from station.robots import load_robot

SESSION = ROOT / "recordings" / "sim_irb120_seed0.h5"
LONG_SEARCH_RESTARTS = 200

# Before issue 16 (c87d305), this machine (2 cores shared by 7 sessions), medians.
TODAY: dict[str, float] = {
    "motion_time_s": 379.5,  # the 120-pose plan (seed 0) in its order, this motion model
    "motion_time_old_model_s": 416.7,  # the same, the virtual cell's old 60 deg/s model
    "sim_collect_s_at_0.1": 53.8,  # station run --sim, collection at time scale 0.1
    "identify_s": 1.515, "identify_ratio": 13.99,
    "certify_s": 3.552, "certify_ratio": 22.25,
    "verify_s": 1.964, "verify_ratio": 8.15,
    "tui_identify_s": 1.833,
}


def motion_figures(seed: int = 0, n: int = 120) -> dict[str, Any]:
    """Visiting order against D-optimal's order and against a longer search."""
    settings = load_config(None).plan_settings(n=n, seed=seed)
    started = time.perf_counter()
    plan = make_plan(settings, compare_random=False)
    plan_s = time.perf_counter() - started
    robot = load_robot(settings.robot)
    nodes = np.vstack([settings.start_deg, plan.joints_deg])
    cost = motion_profile(settings, robot).time_matrix_s(nodes)
    i, j = np.triu_indices(nodes.shape[0], 1)
    moves = check_moves(robot, nodes[i], nodes[j], settings.anchor_mm, settings.hook_mm,
                        settings.workspace.cable_clearance_mm)
    forbidden = np.zeros(cost.shape, bool)
    forbidden[i[~moves.ok], j[~moves.ok]] = True
    forbidden |= forbidden.T
    penalised = cost + FORBIDDEN_MOVE_S * forbidden
    started = time.perf_counter()
    best = order_tour(penalised, 0, restarts=LONG_SEARCH_RESTARTS, seed=seed + 1)
    search_s = time.perf_counter() - started
    return {
        "n_poses": plan.n_poses,
        "motion_time_s": plan.motion_time_s,
        "selection_order_s": plan.unordered_motion_time_s,
        "long_search_s": path_cost(penalised, best),
        "long_search_restarts": LONG_SEARCH_RESTARTS,
        "long_search_wall_s": search_s,
        "plan_wall_s": plan_s,
        "clear_move_share": float(np.mean(moves.ok)),
        "replaced_or_dropped": len(plan.dropped),
    }


def prediction_figures(ns: tuple[int, ...] = (30, 60, 120), seed: int = 0) -> list[dict]:
    """Per n: the plan's estimated robot time and predicted aligned 3D error, and the
    aligned 3D hook error the virtual cell measures for a calibration from that plan.

    The plan for n is the one `station plan --target-mm X` picks when X is its prediction
    (the same make_plan, seed and pool): measured over predicted is the issue's check of
    the prediction."""
    config = load_config(None)
    sigma = length_sigma_mm(config.sim.length_noise_mm, config.collect.n_samples,
                            config.sim.flange_resolution_mm)
    workspace = workspace_poses(config.plan_settings())
    rows = []
    for n in ns:
        settings = config.plan_settings(n=n, seed=seed)
        plan = make_plan(settings, compare_random=False)
        rows.append({
            "n": n,
            "robot_time_s": estimate_robot_time(plan.joints_deg, settings,
                                                config.collect_settings()).total_s,
            "predicted_3d_mm": predicted_position_sigma_mm(
                plan.joints_deg, settings, length_sigma=sigma,
                geometry_sigma=GeometrySigma.from_geometry(config.geometry),
                workspace_deg=workspace,
                readout_sigma=readout_sigma_mm(config.sim.flange_resolution_mm)),
            "measured_3d_mm": measured_3d_mm(n, seed),
        })
    return rows


def measured_3d_mm(n: int, seed: int = 0) -> float:
    """The virtual cell's aligned 3D hook error (RMS over 300 fresh poses, mm) of the
    default calibration (cartesian, MAP, robust) from an n-pose plan collected on it."""
    with tempfile.TemporaryDirectory() as tmp:
        session = collect_sim(Path(tmp) / f"n{n}.h5", n=n, seed=seed)
    cal = identify(session.data, "cartesian")
    fresh, joints = fresh_poses(session.cell)
    return float(truth_figures(cal, session.cell, fresh, joints)["hook_3d_rms_mm"])


TUI_STEP = """
import asyncio, sys, time
from pathlib import Path
from station.config.cell import load_config
from station.tui.app import StationApp
from station.tui.screens.identify import IdentifyScreen
from station.tui.state import TuiOptions

async def main(session):
    app = StationApp(load_config(None), TuiOptions(sim=False, seed=0, frozen_clock=True),
                     first_screen=IdentifyScreen)
    app.state.session_path = session
    async with app.run_test(size=(100, 30)) as pilot:
        while getattr(app.screen, "n_poses", 0) == 0:
            await pilot.pause(0.02)
        start = time.perf_counter()
        app.screen.action_run()
        while app.state.calibration is None or app.screen.running:
            await pilot.pause(0.01)
        print(time.perf_counter() - start)

asyncio.run(main(Path(sys.argv[1])))
"""


def _wall_s(argv: list[str], runs: int) -> float:
    """Median wall time of `runs` fresh processes (after one warm-up run); exit 0 or 1 (a
    certificate that is not PASS) count, anything else is an error."""
    times = []
    for k in range(runs + 1):
        started = time.perf_counter()
        done = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        if done.returncode not in (0, 1):
            raise RuntimeError(f"{' '.join(argv)}: exit {done.returncode}: {done.stderr}")
        if k:
            times.append(time.perf_counter() - started)
    return statistics.median(times)


def _tui_step_s(session: Path, runs: int) -> float:
    times = []
    for k in range(runs + 1):
        shutil.copy(SESSION, session)  # the step writes its calibration next to it
        out = subprocess.run([sys.executable, "-c", TUI_STEP, str(session)], check=True,
                             capture_output=True, text=True).stdout
        if k:
            times.append(float(out.strip().splitlines()[-1]))
    return statistics.median(times)


def wall_figures(runs: int = 5) -> dict[str, float]:
    """Cold wall times (s, medians) of the commands, and `import numpy` for the ratios."""
    station = [sys.executable, "-m", "station.cli"]
    # timed as installed: a wheel's modules are compiled by pip; an editable install run
    # with PYTHONDONTWRITEBYTECODE set would compile about 90 of them again in every process
    subprocess.run([sys.executable, "-m", "compileall", "-q", str(ROOT / "station"),
                    str(ROOT / "drivers")], check=True, stdout=subprocess.DEVNULL)
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        session = work / "session.h5"
        shutil.copy(SESSION, session)
        figures = {"numpy_s": _wall_s([sys.executable, "-c", "import numpy"], runs)}
        figures["identify_s"] = _wall_s(
            [*station, "identify", str(DEFAULT_DATA), "--out", str(work / "cal.json")], runs)
        figures["certify_s"] = _wall_s(
            [*station, "certify", str(session), "--out", str(work / "cert"), "--force",
             "--registry", str(work / "registry.sqlite")], runs)
        figures["verify_s"] = _wall_s(
            [*station, "verify", str(work / "cert" / "certificate.json"), str(session)], runs)
        figures["tui_identify_s"] = _tui_step_s(work / "tui.h5", runs)
    for name in ("identify", "certify", "verify", "tui_identify"):
        figures[f"{name}_ratio"] = figures[f"{name}_s"] / figures["numpy_s"]
    return figures


def format_downtime(motion: dict[str, Any], predictions: list[dict],
                    wall: dict[str, float] | None) -> str:
    """Markdown: each figure beside today's."""
    lines = [
        "# Robot downtime: motion time of the 120-pose plan (seed 0)", "",
        "| figure | now | today (c87d305) |", "|---|---|---|",
        f"| motion time in visiting order, s | {motion['motion_time_s']:.1f} | "
        f"{TODAY['motion_time_s']:.1f} (its plan in D-optimal order) |",
        f"| the same poses in D-optimal order, s | {motion['selection_order_s']:.1f} | |",
        f"| ratio to today's order | {motion['motion_time_s'] / TODAY['motion_time_s']:.3f} | |",
        f"| best of {motion['long_search_restarts']} restarts, s | "
        f"{motion['long_search_s']:.1f} | |",
        f"| visiting order / best found | "
        f"{motion['motion_time_s'] / motion['long_search_s']:.3f} | |",
        f"| moves between the plan's poses that keep the cable clear | "
        f"{motion['clear_move_share']:.0%} | not checked |",
        f"| poses replaced or dropped for the clearance | {motion['replaced_or_dropped']} | |",
        f"| station plan wall time, s | {motion['plan_wall_s']:.1f} | |",
        "", "# Fewer poses: estimated robot time and predicted aligned 3D error", "",
        "| n | estimated robot time, s | predicted aligned 3D RMS, mm | measured on the "
        "virtual cell, mm | measured / predicted |", "|---|---|---|---|---|",
        *[f"| {r['n']} | {r['robot_time_s']:.0f} | {r['predicted_3d_mm']:.4f} | "
          f"{r['measured_3d_mm']:.4f} | {r['measured_3d_mm'] / r['predicted_3d_mm']:.2f} |"
          for r in predictions],
    ]
    if wall is not None:
        lines += [
            "", "# Answers: cold wall time, whole process (median), and ratio to import numpy",
            "", "| command | now, s | now / numpy | today, s | today / numpy |",
            "|---|---|---|---|---|",
            f"| python -c \"import numpy\" | {wall['numpy_s']:.3f} | 1 | | |",
        ]
        for name, label in (("identify", "station identify robotcali_120.csv (10-fold CV)"),
                            ("certify", "station certify (120-pose session)"),
                            ("verify", "station verify"),
                            ("tui_identify", "TUI identification step")):
            today_ratio = TODAY.get(f"{name}_ratio")
            lines.append(
                f"| {label} | {wall[f'{name}_s']:.3f} | {wall[f'{name}_ratio']:.1f} | "
                f"{TODAY[f'{name}_s']:.3f} | "
                f"{'' if today_ratio is None else f'{today_ratio:.1f}'} |")
    return "\n".join(lines)
