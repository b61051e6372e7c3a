"""Robust identification on the virtual cell and on RobotCali: the acceptance figures.

Virtual-cell sessions (collected over the real transports, in this process) with and
without faults of the cable reading (`gross=`, `creep=`, `station.sim.reading_faults`),
each identified with the default robust MAP fit and judged against the cell's truth on
fresh poses it never saw:

  truth RMSE    predicted minus true cable length on the fresh poses, mm
  zero aside    the same with its mean removed: without the cable zero, which a drift
                correction can only refer to the first reference visit (noise and all)
  hook 3D RMS   predicted minus true hook position after the best rigid alignment, mm

For a gross-error session the poses each fault block covered are known from the cell's
motion log, so the share of corrupted poses flagged, of good poses flagged, and the
blocks found can be scored. RobotCali (120 real poses): robust default against the plain
fit (`loss linear`).
"""

from __future__ import annotations

import dataclasses
import tempfile
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np

from station.benchmarks.inputs import DEFAULT_DATA, SIM_CONFIG
from station.config.cell import CellConfig, load_config
from station.identify.calibrate import Settings, calibrate
from station.identify.metrics import length_metrics
from station.model.calibration import Calibration
from station.model.data import PoseData
from station.plan.design import candidate_pool, make_plan
from station.plan.reference import reference_rows, with_reference_visits
from station.run.collection import CollectRequest, SimRequest, collect_session
from station.run.sim_cell import sim_settings
from station.session import load_poses, read_poses, read_session
from station.sim import VirtualCell
from station.sim.process import SimProcess
from station.sim.reading_faults import ReadingFaults
from station.sim.truth_check import aligned_distances_mm

POSE_S = 3.0  # the paired creep case's time per pose (its clock; the cell's creep is per pose)


@dataclasses.dataclass
class SimSession:
    """A collected virtual-cell session and what the cell knows about it."""

    path: Path
    data: PoseData
    cell: SimProcess  # stopped; truth and motion log kept
    gross_rows: np.ndarray  # bool per stored pose: its reading was in a gross block
    gross_blocks: list[tuple[int, int]]  # stored rows (first, last) of each fault block


def collect_sim(out: Path, *, n: int = 120, seed: int = 0, faults: str = "",
                reference_every: int | None = None, time_scale: float = 0.01) -> SimSession:
    """Plan `n` poses (with reference visits), collect them unattended on the virtual cell."""
    config = load_config(SIM_CONFIG)
    plan_settings = config.plan_settings(n=n, seed=seed)
    joints = make_plan(plan_settings, compare_random=False).joints_deg
    if reference_every:
        joints = with_reference_visits(joints, reference_every, plan_settings)
    outcome = collect_session(CollectRequest(
        cell=config, plan_joints_deg=joints,
        sim=SimRequest(seed=seed, faults=faults, time_scale=time_scale)), out)
    if not outcome.complete:
        raise RuntimeError(f"{out}: the collection did not complete")
    cell = outcome.cell
    gross, blocks = _gross_rows(cell, read_session(out).poses.t_start_s)
    return SimSession(out, read_poses(out), cell, gross, blocks)


def _gross_rows(cell: SimProcess, t_start_s: np.ndarray
                ) -> tuple[np.ndarray, list[tuple[int, int]]]:
    """(bool per stored pose: its reading was in a gross block, the stored rows (first,
    last) of each block). The cell lays its faults out over the visits (the moves it was
    read after, `VirtualCell.visit_of`) and ran in its own process: the same faults drawn
    again from its settings, each pose's move found in the motion log the cell kept."""
    s = cell.settings
    faults = ReadingFaults(s.faults.gross, s.faults.creep_mm, s.n_poses, s.seed)
    starts = np.array([move.start_wall_s for move in cell.moves()])
    moves = np.searchsorted(starts, t_start_s, side="right") - 1
    visits = np.unique(moves, return_inverse=True)[1]  # every stored pose is one visit
    gross = np.array([faults.gross_mm(int(v)) != 0.0 for v in visits], bool)
    blocks = []
    for block in faults.blocks:
        rows = np.flatnonzero((visits >= block.first) & (visits <= block.last))
        if rows.size:
            blocks.append((int(rows[0]), int(rows[-1])))
    return gross, blocks


def fresh_poses(cell: VirtualCell | SimProcess, n: int = 300, seed: int = 0
                ) -> tuple[PoseData, np.ndarray]:
    """(fresh poses read as the station would, with TRUE lengths; their true joints)."""
    settings = load_config(SIM_CONFIG).plan_settings(n=n, seed=seed)
    joints = candidate_pool(settings, n, np.random.default_rng(seed + 7919))
    return cell.fresh_poses(joints), joints


def truth_figures(cal: Calibration, cell: VirtualCell | SimProcess, fresh: PoseData,
                  true_joints: np.ndarray) -> dict:
    """The calibration against the cell's truth on fresh poses (module docstring)."""
    error = cal.predict_mm(fresh) - fresh.length_mm
    lengths = length_metrics(error)
    model = cal.cable_model(fresh)
    hook = length_metrics(aligned_distances_mm(model.hook_positions_mm(cal.values),
                                               cell.truth.hook_position_mm(true_joints)))["rmse_mm"]
    return {"truth_rmse_mm": lengths["rmse_mm"], "truth_max_mm": lengths["max_mm"],
            "truth_zero_aside_mm": float(np.std(error)), "hook_3d_rms_mm": hook}


def detection(cal: Calibration, session: SimSession) -> dict:
    """How the flagged poses and blocks compare with the corrupted ones."""
    flagged = np.zeros(session.data.n_poses, bool)
    flagged[cal.outliers] = True
    bad = session.gross_rows
    found = [tuple(b) for b in cal.report.outlier_blocks or []]
    return {
        "corrupted": int(bad.sum()),
        "corrupted_flagged_share": float(flagged[bad].mean()) if bad.any() else None,
        "good_flagged_share": float(flagged[~bad].mean()),
        "true_blocks": session.gross_blocks,
        "reported_blocks": found,
        "each_block_reported": all(b in found for b in session.gross_blocks),
    }


def identify(data: PoseData, model: str, **changes) -> Calibration:
    """The default identification with the virtual cell's configured hook."""
    config = load_config(SIM_CONFIG)
    hook = tuple(float(v) for v in config.geometry.hook_mm)
    return calibrate(data, Settings(model=model, hook_mm=hook, robot=config.robot,  # type: ignore
                                    **changes))


def run_sim(seed: int = 0, log: Callable[[str], None] = print) -> dict[str, Any]:
    """Every virtual-cell scenario of the acceptance, identified with both models."""
    scenarios = {
        "clean": {},
        "gross=0.2": {"faults": "gross=0.2"},
        "clean, reference every 10": {"reference_every": 10},
        "creep=0.3, reference every 10": {"faults": "creep=0.3", "reference_every": 10},
        "creep=0.3, no reference": {"faults": "creep=0.3"},
    }
    results: dict[str, Any] = {}
    with tempfile.TemporaryDirectory() as tmp:
        fresh = None
        for k, (name, options) in enumerate(scenarios.items()):
            session = collect_sim(Path(tmp) / f"s{k}.h5", seed=seed, **options)
            if fresh is None:
                fresh = fresh_poses(session.cell, seed=seed)
            entry: dict[str, Any] = {"n_poses": session.data.n_poses}
            for model in ("joints", "cartesian"):
                cal = identify(session.data, model)
                figures = truth_figures(cal, session.cell, *fresh)
                figures.update({
                    "outliers": len(cal.outliers),
                    "outlier_blocks": cal.report.outlier_blocks,
                    "drift": (cal.report.drift or {}).get("status"),
                    "drift_range_mm": (cal.report.drift or {}).get("range_mm"),
                })
                if session.gross_rows.any():
                    figures["detection"] = detection(cal, session)
                entry[model] = figures
            results[name] = entry
            log(f"{name}: " + "; ".join(
                f"{m} truth {entry[m]['truth_rmse_mm']:.4f} mm, hook 3D "
                f"{entry[m]['hook_3d_rms_mm']:.4f} mm, {entry[m]['outliers']} flagged, drift "
                f"{entry[m]['drift']}" for m in ("joints", "cartesian")))
    return results


def run_robotcali(log: Callable[[str], None] = print) -> dict[str, Any]:
    """RobotCali 120: robust default against the plain (linear-loss) fit, both models."""
    data = load_poses(DEFAULT_DATA)
    out: dict[str, Any] = {}
    for model in ("joints", "cartesian"):
        robust = calibrate(data, Settings(model=model))  # type: ignore[arg-type]
        plain = calibrate(data, Settings(model=model, loss="linear"))  # type: ignore[arg-type]
        out[model] = {
            "robust": {"after": robust.metrics["after"], "cv": robust.metrics["cv"],
                       "outliers": list(robust.outliers)},
            "linear": {"after": plain.metrics["after"], "cv": plain.metrics["cv"],
                       "outliers": list(plain.outliers)},
        }
        for kind in ("after", "cv"):
            a, b = robust.metrics[kind]["rmse_mm"], plain.metrics[kind]["rmse_mm"]
            out[model][f"{kind}_rmse_change"] = a / b - 1.0
        log(f"robotcali {model}: RMSE robust {robust.metrics['after']['rmse_mm']:.4f} / plain "
            f"{plain.metrics['after']['rmse_mm']:.4f} mm, CV {robust.metrics['cv']['rmse_mm']:.4f}"
            f" / {plain.metrics['cv']['rmse_mm']:.4f} mm, flagged {len(robust.outliers)}")
    return out


@dataclasses.dataclass
class PairedCell:
    """The virtual cell of the paired cases, its fresh truth poses and its reading noise."""

    config: CellConfig
    cell: VirtualCell
    fresh: tuple[PoseData, np.ndarray]  # fresh poses with true lengths, their true joints
    noise_mm: float  # the length noise of one pose's sample mean

    @classmethod
    def for_seed(cls, seed: int) -> PairedCell:
        config = load_config(SIM_CONFIG)
        cell = VirtualCell(sim_settings(config, seed=seed))
        noise_mm = config.sim.length_noise_mm / np.sqrt(config.collect_settings().n_samples)
        return cls(config, cell, fresh_poses(cell, seed=seed), noise_mm)

    def fits(self, exact: PoseData, offset_mm: np.ndarray, model: str, draws: int,
             first_seed: int) -> Iterator[tuple[Calibration, dict, Calibration, dict]]:
        """Per noise draw k (generator seed first_seed + k): the fit of `exact` plus the
        noise and its truth figures, then the same with `offset_mm` added."""
        n = exact.n_poses
        for k in range(draws):
            rng = np.random.default_rng(first_seed + k)
            clean = dataclasses.replace(exact, length_mm=exact.length_mm
                                        + rng.normal(0.0, self.noise_mm, n))
            moved = dataclasses.replace(clean, length_mm=clean.length_mm + offset_mm)
            clean_cal = identify(clean, model, cv_folds=0)
            clean_figures = truth_figures(clean_cal, self.cell, *self.fresh)
            cal = identify(moved, model, cv_folds=0)
            yield clean_cal, clean_figures, cal, truth_figures(cal, self.cell, *self.fresh)


def paired_gross(seed: int = 0, draws: int = 12, fraction: float = 0.2) -> dict[str, Any]:
    """The gross-error criterion without the run-to-run noise of the figures: the plan's
    poses as the cell reads them (true lengths plus the noise of a 20-sample mean), fitted
    clean and with `fraction` of them in the cell's gross blocks, `draws` noise draws;
    the ratio of each truth figure (gross / clean) and how often exactly the corrupted
    poses were flagged."""
    paired = PairedCell.for_seed(seed)
    plan = make_plan(paired.config.plan_settings(n=120, seed=seed),
                     compare_random=False).joints_deg
    exact = paired.cell.fresh_poses(plan)
    n = exact.n_poses
    faults = ReadingFaults(fraction, 0.0, n, seed)
    offset = np.array([faults.gross_mm(k) for k in range(n)])
    bad = np.flatnonzero(offset)
    out: dict[str, Any] = {"draws": draws, "corrupted": int(bad.size)}
    for model in ("joints", "cartesian"):
        truth, hook, exact_flags = [], [], 0
        for _, a, cal, b in paired.fits(exact, offset, model, draws, 1000 * seed):
            truth.append(b["truth_rmse_mm"] / a["truth_rmse_mm"])
            hook.append(b["hook_3d_rms_mm"] / a["hook_3d_rms_mm"])
            exact_flags += sorted(cal.outliers) == bad.tolist()
        out[model] = {"truth_ratio_mean": float(np.mean(truth)),
                      "truth_ratio_max": float(np.max(truth)),
                      "hook_ratio_mean": float(np.mean(hook)),
                      "hook_ratio_max": float(np.max(hook)),
                      "exactly_flagged": exact_flags}
    return out


def paired_creep(seed: int = 0, draws: int = 12, creep_mm: float = 0.3, every: int = 10
                 ) -> dict[str, Any]:
    """The creep criterion without the run-to-run noise of the figures: the plan with
    reference visits as the cell reads it (noise of a 20-sample mean, a pose every
    POSE_S seconds), fitted without creep and with the cell's `creep_mm` warm-up, `draws`
    noise draws; the ratio of each truth figure (creep / drift-free): mean, sd and worst
    over the draws, and how often a drift was found with and without the creep."""
    paired = PairedCell.for_seed(seed)
    plan_settings = paired.config.plan_settings(n=120, seed=seed)
    plan = make_plan(plan_settings, compare_random=False).joints_deg
    plan = with_reference_visits(plan, every, plan_settings)
    n = plan.shape[0]
    exact = dataclasses.replace(paired.cell.fresh_poses(plan),
                                time_s=1.7e9 + POSE_S * np.arange(n),
                                reference=reference_rows(plan))
    faults = ReadingFaults(0.0, creep_mm, n, seed)
    creep = np.array([faults.creep_at_mm(k) for k in range(n)])
    out: dict[str, Any] = {"draws": draws, "n_visits": int(exact.reference.sum())}
    for model in ("joints", "cartesian"):
        ratios: dict[str, list[float]] = {"truth_rmse_mm": [], "truth_zero_aside_mm": [],
                                          "hook_3d_rms_mm": []}
        found = false_alarms = 0
        for drift_free, a, cal, b in paired.fits(exact, creep, model, draws, 2000 * seed):
            for key, values in ratios.items():
                values.append(b[key] / a[key])
            found += cal.report.drift["status"] == "found"
            false_alarms += drift_free.report.drift["status"] == "found"
        out[model] = {f"{key}_ratio_mean": float(np.mean(v)) for key, v in ratios.items()}
        out[model].update({f"{key}_ratio_max": float(np.max(v)) for key, v in ratios.items()})
        out[model].update({f"{key}_ratio_sd": float(np.std(v)) for key, v in ratios.items()})
        out[model]["drift_found"] = found
        out[model]["drift_free_found"] = false_alarms
    return out
