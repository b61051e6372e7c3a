"""Validation benchmark: the acceptance figures of compensation on the virtual cell.

For each seed (BENCH_VALIDATE_SEEDS, default 0,1,2,3): `station run --sim` (120-pose
plan, identification without cross-validation, the cartesian model) then a validation
run on BENCH_VALIDATE_N (default 30) fresh poses, at BENCH_VALIDATE_TIME_SCALE (default
0.03). Prints the distance error (cable) and the true 3D hook error per seed, compensated
against uncompensated. About a minute per seed on 2 cores.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path

from station.benchmarks.inputs import env_list, env_number
from station.config.cell import load_config
from station.run.collection import SimRequest
from station.run.pipeline import PipelineRequest, run_pipeline


def main() -> None:
    seeds = list(env_list("BENCH_VALIDATE_SEEDS", "0,1,2,3", int))
    n = env_number("BENCH_VALIDATE_N", "30", int)
    scale = env_number("BENCH_VALIDATE_TIME_SCALE", "0.03", float)
    print(f"# Compensation on the virtual cell ({n} validation poses, cartesian calibration)\n")
    print("| seed | distance RMSE uncompensated | compensated | ratio | true 3D RMSE "
          "uncompensated | compensated | ratio | removed about / along axis 1 |")
    print("|---|---|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory(prefix="bench-validate-") as tmp:
        for seed in seeds:
            request = PipelineRequest(cell=load_config(None), sim=SimRequest(seed=seed,
                                      time_scale=scale), cv_folds=0, truth_poses=100,
                                      validate_poses=n)
            result = run_pipeline(request, Path(tmp) / f"s{seed}", report=lambda _: None)
            doc = json.loads((result.out / "validation.json").read_text())
            u, c = doc["uncompensated"]["rmse_mm"], doc["compensated"]["rmse_mm"]
            t = doc["truth_3d_mm"]
            tu, tc = t["uncompensated"]["rmse_mm"], t["compensated"]["rmse_mm"]
            removed = t["removed"]
            print(f"| {seed} | {u:.4f} mm | {c:.4f} mm | {c / u:.3f} | {tu:.4f} mm | {tc:.4f} mm"
                  f" | {tc / tu:.3f} | {removed['rotation_about_axis1_deg']:+.4f} deg / "
                  f"{removed['shift_along_axis1_mm']:+.4f} mm |", flush=True)
