"""Robust identification: gross-error blocks and cable-zero creep on the virtual cell, and
RobotCali with the robust default against the plain fit (station/benchmarks/robust.py).

BENCH_ROBUST_SEED (default 0) picks the virtual cell. Five 120-pose collections at time
scale 0.01 (about two minutes on 2 cores), then the gross-error and the creep cases paired
over 12 noise draws of the same poses (about a minute each).
"""

from __future__ import annotations

import json

from station.benchmarks.inputs import env_number
from station.benchmarks.robust import paired_creep, paired_gross, run_robotcali, run_sim


def main() -> None:
    seed = env_number("BENCH_ROBUST_SEED", "0", int)
    sim = run_sim(seed)
    clean, gross = sim["clean"], sim["gross=0.2"]
    drift_free, creep = sim["clean, reference every 10"], sim["creep=0.3, reference every 10"]
    print()
    print(f"| scenario (seed {seed}) | model | truth RMSE mm | zero aside mm | hook 3D RMS mm "
          "| flagged | drift |")
    print("|---|---|---:|---:|---:|---:|---|")
    for name, entry in sim.items():
        for model in ("joints", "cartesian"):
            e = entry[model]
            print(f"| {name} | {model} | {e['truth_rmse_mm']:.4f} | {e['truth_zero_aside_mm']:.4f} "
                  f"| {e['hook_3d_rms_mm']:.4f} | {e['outliers']} | {e['drift']} |")
    print()
    for model in ("joints", "cartesian"):
        d = gross[model]["detection"]
        change = gross[model]["truth_rmse_mm"] / clean[model]["truth_rmse_mm"] - 1
        hook = gross[model]["hook_3d_rms_mm"] / clean[model]["hook_3d_rms_mm"] - 1
        print(f"gross=0.2 {model}: vs clean truth RMSE {change:+.1%}, hook 3D {hook:+.1%}; "
              f"corrupted flagged "
              f"{d['corrupted_flagged_share']:.1%} of {d['corrupted']}, "
              f"good flagged {d['good_flagged_share']:.1%}; blocks {d['true_blocks']} -> reported "
              f"{d['reported_blocks']} (each reported: {d['each_block_reported']})")
        c, f = creep[model], drift_free[model]
        print(f"creep=0.3 + reference every 10 {model}: vs drift-free truth RMSE "
              f"{c['truth_rmse_mm'] / f['truth_rmse_mm'] - 1:+.1%}, zero aside "
              f"{c['truth_zero_aside_mm'] / f['truth_zero_aside_mm'] - 1:+.1%}, hook 3D "
              f"{c['hook_3d_rms_mm'] / f['hook_3d_rms_mm'] - 1:+.1%}; drift {c['drift']} "
              f"({c['drift_range_mm']:.3f} mm)")
    print()
    paired = paired_gross(seed)
    for model in ("joints", "cartesian"):
        p = paired[model]
        print(f"gross=0.2 paired over {paired['draws']} noise draws, {model}: truth RMSE "
              f"{p['truth_ratio_mean'] - 1:+.1%} mean ({p['truth_ratio_max'] - 1:+.1%} worst), "
              f"hook 3D {p['hook_ratio_mean'] - 1:+.1%} ({p['hook_ratio_max'] - 1:+.1%}); exactly "
              f"the {paired['corrupted']} corrupted poses flagged in {p['exactly_flagged']} of "
              f"{paired['draws']}")
    creep_paired = paired_creep(seed)
    for model in ("joints", "cartesian"):
        p = creep_paired[model]
        print(f"creep=0.3 with {creep_paired['n_visits']} visits, paired over "
              f"{creep_paired['draws']} draws, {model}: truth RMSE "
              f"{p['truth_rmse_mm_ratio_mean'] - 1:+.1%} (sd {p['truth_rmse_mm_ratio_sd']:.1%}, "
              f"{p['truth_rmse_mm_ratio_max'] - 1:+.1%} worst), zero aside "
              f"{p['truth_zero_aside_mm_ratio_mean'] - 1:+.1%} "
              f"({p['truth_zero_aside_mm_ratio_max'] - 1:+.1%}), hook 3D "
              f"{p['hook_3d_rms_mm_ratio_mean'] - 1:+.1%} "
              f"({p['hook_3d_rms_mm_ratio_max'] - 1:+.1%}); drift found in {p['drift_found']}, "
              f"in the drift-free run in {p['drift_free_found']}")
    print()
    cali = run_robotcali()
    print(json.dumps({m: {k: v for k, v in e.items() if k.endswith("change")}
                      for m, e in cali.items()}, indent=1))
