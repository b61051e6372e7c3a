"""The realistic virtual cell against the clean one: geometric fits, term families, adequacy.

For each cell configuration (fixtures/cells/sim.toml, and sim-real.toml with the errors a
real robot and sensor add: `station.sim.errors`) and seed, `station run --sim
--validate N` (`run.pipeline.run_pipeline`: plan, collection, identification with
`--terms auto`, the truth check, a validation run of the cartesian calibration); then the
same session identified again with `--terms none` and checked against the same truth.
Per model and fit: the terms chosen, the prior's scale factors, the adequacy test, the
in-sample and cross-validated RMSE, the length error against the true lengths and the
aligned 3D hook error on fresh poses; per run the validation's compensated distance error
and true 3D error. Figures, not pass/fail (the issue's acceptance is read off them).
"""

from __future__ import annotations

import json
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from station.benchmarks.reports import number
from station.config.cell import FIXTURES_DIR, CellConfig, load_config
from station.run.collection import SimRequest
from station.run.identify import IdentifyRequest
from station.run.pipeline import PipelineRequest, identify_session, run_pipeline
from station.sim.truth_check import truth_check, truth_joints

CONFIGS = (str(FIXTURES_DIR / "cells" / "sim.toml"), str(FIXTURES_DIR / "cells" / "sim-real.toml"))
MODELS = ("joints", "cartesian")


def _figures(cal: Any, truth: dict[str, Any]) -> dict[str, Any]:
    adequacy = cal.report.adequacy or {}
    cv = cal.metrics.get("cv") or {}
    return {
        "terms": list((cal.report.terms or {}).get("families") or []),
        "prior_scale": dict(((cal.report.prior or {}).get("scale") or {}).get("factors")
                            or {}),
        "adequate": adequacy.get("adequate"),
        "chi2_per_dof": adequacy.get("chi2_per_dof"),
        "residual_sigma_mm": adequacy.get("residual_sigma_mm"),
        "sensor_sigma_mm": adequacy.get("sensor_sigma_mm"),
        "in_sample_rmse_mm": cal.metrics["after"]["rmse_mm"],
        "cv_rmse_mm": cv.get("rmse_mm"),
        "outliers": len(cal.outliers),
        "truth_length_rmse_mm": truth["calibrated"]["rmse_mm"],
        "truth_3d_rmse_mm": truth["position_3d_mm"]["calibrated"]["rmse_mm"],
    }


def run_one(config: CellConfig, seed: int, out: Path, *, time_scale: float, validate: int,
            cv_folds: int = 10, truth_poses: int = 300, faults: str | None = None
            ) -> dict[str, Any]:
    """One seed of one cell: the pipeline with `auto`, then `none` on its session."""
    request = PipelineRequest(cell=config, sim=SimRequest(seed=seed, time_scale=time_scale,
                                                          faults=faults),
                              cv_folds=cv_folds, truth_poses=truth_poses,
                              validate_poses=validate)
    result = run_pipeline(request, out, report=lambda _: None)
    cell = result.collect.cell  # type: ignore[union-attr]
    settings = config.plan_settings(n=request.n_poses, seed=seed)
    fresh_joints = truth_joints(settings, truth_poses, np.random.default_rng(seed + 7919))
    fresh = cell.fresh_poses(fresh_joints)
    true_hook = cell.settled_truth.hook_position_mm(fresh_joints)
    row: dict[str, Any] = {"seed": seed, "fits": {}}
    for model in MODELS:
        auto = result.calibrations[model]
        row["fits"][f"{model} auto"] = _figures(auto, result.truth[model])
        none = identify_session(result.session_path, IdentifyRequest(
            method=request.method, model=model, cv_folds=cv_folds, seed=seed, terms=())
        ).calibration
        row["fits"][f"{model} none"] = _figures(none, truth_check(none, fresh, true_hook))
    validation = result.summary.get("validation") or {}
    truth_3d = validation.get("truth_3d_rmse_mm") or {}
    certificate = out / "certificate.json"
    row["certificate"] = None
    if certificate.is_file():
        acceptance = json.loads(certificate.read_text(encoding="utf-8"))["acceptance"]
        row["certificate"] = {"verdict": acceptance["verdict"], "failed": acceptance["failed"]}
    cartesian = result.calibrations["cartesian"]
    row["outlier_blocks"] = cartesian.report.outlier_blocks or []
    row["validation"] = {"compensated_mm": validation.get("compensated"),
                         "uncompensated_mm": validation.get("uncompensated"),
                         "true_3d_compensated_mm": truth_3d.get("compensated"),
                         "true_3d_uncompensated_mm": truth_3d.get("uncompensated")}
    return row


HOOK_FAULT = "hook=3,hook_after=60"  # the hook knocked 3 mm off after pose 60


def run_realistic(seeds: tuple[int, ...], configs: tuple[str, ...] = CONFIGS, *,
                  time_scale: float = 0.01, validate: int = 30, hook_fault: bool = True,
                  log: Callable[[str], None] = print) -> dict[str, Any]:
    """Every configuration and seed (module docstring); with `hook_fault`, the first seed
    of the first configuration again with the hook moved after pose 60 (HOOK_FAULT)."""
    doc: dict[str, Any] = {"time_scale": time_scale, "validate_poses": validate, "cells": {}}
    with tempfile.TemporaryDirectory(prefix="bench-realistic-") as tmp:
        for path in configs:
            config = load_config(path)
            rows = []
            for seed in seeds:
                log(f"{Path(path).name} seed {seed} ...")
                rows.append(run_one(config, seed, Path(tmp) / f"{Path(path).stem}-{seed}",
                                    time_scale=time_scale, validate=validate))
            doc["cells"][Path(path).name] = rows
        if hook_fault:
            name = f"{Path(configs[0]).name}, --faults {HOOK_FAULT}"
            log(f"{name} seed {seeds[0]} ...")
            doc["cells"][name] = [run_one(load_config(configs[0]), seeds[0],
                                          Path(tmp) / "hook-fault", time_scale=time_scale,
                                          validate=validate, faults=HOOK_FAULT)]
    return doc


def format_markdown(doc: dict[str, Any]) -> str:
    lines = [f"# The realistic virtual cell (time scale {doc['time_scale']:g}, validation "
             f"{doc['validate_poses']} poses)", ""]
    for name, rows in doc["cells"].items():
        lines += [f"## {name}", "",
                  "| seed | fit | terms | prior scale | adequate (chi2/dof) | in-sample / CV "
                  "RMSE mm | truth length RMSE mm | aligned 3D RMSE mm |",
                  "|---|---|---|---|---|---|---|---|"]
        for row in rows:
            for fit, f in row["fits"].items():
                scale = ", ".join(f"{g} {v:.2f}" for g, v in f["prior_scale"].items())
                lines.append(
                    f"| {row['seed']} | {fit} | {', '.join(f['terms']) or 'none'} | {scale} | "
                    f"{f['adequate']} ({number(f['chi2_per_dof'], 2)}) | "
                    f"{number(f['in_sample_rmse_mm'])} / {number(f['cv_rmse_mm'])} | "
                    f"{number(f['truth_length_rmse_mm'])} | {number(f['truth_3d_rmse_mm'])} |")
        lines += ["", "| seed | validation distance RMSE uncompensated / compensated mm | "
                  "true 3D RMSE uncompensated / compensated mm | outlier blocks (cartesian) | "
                  "certificate |", "|---|---|---|---|---|"]
        for row in rows:
            v = row["validation"]
            cert = row.get("certificate") or {}
            verdict = (f"{cert['verdict']} ({', '.join(cert['failed']) or '-'})" if cert
                       else "not written")
            blocks = ", ".join(f"{a}-{b}" for a, b in row.get("outlier_blocks", [])) or "none"
            lines.append(f"| {row['seed']} | {number(v['uncompensated_mm'])} / "
                         f"{number(v['compensated_mm'])} | "
                         f"{number(v['true_3d_uncompensated_mm'])} / "
                         f"{number(v['true_3d_compensated_mm'])} | {blocks} | {verdict} |")
        lines.append("")
    return "\n".join(lines)
