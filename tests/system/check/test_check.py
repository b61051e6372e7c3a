"""`station check` on the virtual cell: a calibration that is the cell's truth checks `ok`,
the same cell with its links drifted by 0.3 mm `recalibrate`; both land in the registry in
order, measured on the same stored reference poses; another robot's calibration is refused
unless --other-robot. The drift fault and the check's rules are unit-tested below."""

from __future__ import annotations

import functools
import json

import numpy as np
import pytest

from station.check.compare import choose_reference_poses, thresholds, verdict
from station.config.cell import load_config
from station.errors import StationError
from station.model.calibration import Calibration
from station.model.envelope import Envelope
from station.plan.design import make_plan
from station.registry import Registry, resolve
from station.sim.cell import CellFaults
from station.sim.link_drift import LinkDrift
from station.sim.truth import make_truth
from tests.conftest import FIXTURES

pytestmark = pytest.mark.system

CV_RMSE_MM = 0.01  # thresholds 0.02 (watch) and 0.04 (recalibrate)
SIM = ("--sim", "--seed", "0", "--time-scale", "0.01", "--n", "10")


@functools.cache
def training_plan() -> np.ndarray:
    config = load_config(FIXTURES / "cells" / "sim.toml")
    return make_plan(config.plan_settings(n=40, seed=3), compare_random=False).joints_deg


def truth_calibration(serial: str = "virtual-0") -> Calibration:
    """The virtual cell's (seed 0) true parameters as a cartesian-model calibration, with
    the envelope of a 40-pose plan of the cell: what a perfect calibration would be."""
    config = load_config(FIXTURES / "cells" / "sim.toml")
    g = config.geometry
    truth = make_truth(0, g.anchor_mm, g.hook_mm, g.cable_zero_mm, config.robot)
    plan = training_plan()
    n = plan.shape[0]
    metrics = {k: {"rmse_mm": CV_RMSE_MM, "mean_abs_mm": CV_RMSE_MM, "max_mm": 3 * CV_RMSE_MM}
               for k in ("before", "after", "cv")}
    return Calibration(
        method="truth", model="cartesian", robot=config.robot, n_poses=n,
        values=truth.values.copy(), base_values=truth.nominal_values.copy(),
        sigma=np.full(31, np.nan), identified=np.ones(31, bool), held={}, metrics=metrics,
        residuals_before_mm=np.zeros(n), residuals_after_mm=np.zeros(n),
        cv_residuals_mm=np.zeros(n), outliers=[], condition_number=1.0, elapsed_s=0.0,
        envelope=Envelope.from_joints(plan), robot_serial=serial, controller="virtual IRC5")


def cli(capsys, *args) -> tuple[int, str, str]:
    from station.cli import main

    capsys.readouterr()
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


def test_check_ok_then_recalibrate_with_drift_both_in_the_registry(tmp_path, capsys):
    cal, registry = tmp_path / "cal.json", tmp_path / "history.sqlite"
    truth_calibration().write(cal)
    code, out, err = cli(capsys, "check", *SIM, "--cal", cal, "--out", tmp_path / "c0.json",
                         "--registry", registry)
    assert code == 0, err
    ok = json.loads((tmp_path / "c0.json").read_text())
    assert ok["verdict"] == "ok", ok["rmse_mm"]
    assert ok["n_poses"] == 10 and ok["rmse_mm"] <= ok["thresholds_mm"]["watch"] == 0.02
    assert ok["thresholds_mm"]["recalibrate"] == 0.04 and ok["max_mm"] >= ok["rmse_mm"]
    assert "OK" in out and (tmp_path / "c0.h5").is_file()
    code, out, err = cli(capsys, "check", *SIM, "--drift", "0.3", "--cal", cal, "--out",
                         tmp_path / "c1.json", "--registry", registry, "--plot",
                         tmp_path / "trend.png")
    assert code == 1, err
    drifted = json.loads((tmp_path / "c1.json").read_text())
    assert drifted["verdict"] == "recalibrate" and drifted["rmse_mm"] > 0.1
    assert drifted["reference_joints_deg"] == ok["reference_joints_deg"]  # stored, reused
    assert (tmp_path / "trend.png").read_bytes()[:4] == b"\x89PNG"
    with Registry.open(resolve(str(registry))) as reg:
        checks = reg.entries("virtual-0", kind="check")
    assert [(c["verdict"], c["rmse_mm"]) for c in checks] == [
        ("ok", ok["rmse_mm"]), ("recalibrate", drifted["rmse_mm"])]
    assert checks[0]["id"] < checks[1]["id"]
    assert {f["name"] for f in Registry.open(resolve(str(registry))).entry(checks[1]["id"])
            ["files"]} == {"check.json", "session"}


def test_check_refuses_another_robots_calibration(tmp_path, capsys):
    cal = tmp_path / "cal.json"
    truth_calibration(serial="120-999999").write(cal)
    code, _, err = cli(capsys, "check", *SIM, "--cal", cal, "--out", tmp_path / "c.json",
                       "--registry", tmp_path / "h.sqlite")
    assert code == 2 and "120-999999" in err and "--other-robot" in err
    assert not (tmp_path / "c.json").exists()


def test_reference_poses_spread_over_the_envelope():
    cal = truth_calibration()
    poses = choose_reference_poses(cal, 10)
    assert poses.shape == (10, 6)
    training = cal.envelope.joints_deg
    assert all(np.any(np.all(training == p, axis=1)) for p in poses)  # poses the cell reached
    scaled = poses / cal.envelope.scale_deg
    gaps = np.linalg.norm(scaled[:, None] - scaled[None], axis=2) + np.eye(10) * 1e9
    random = training[np.random.default_rng(0).choice(training.shape[0], 10, replace=False)]
    rgaps = np.linalg.norm((random / cal.envelope.scale_deg)[:, None]
                           - (random / cal.envelope.scale_deg)[None], axis=2) + np.eye(10) * 1e9
    assert gaps.min() > rgaps.min()  # farther apart than a random pick
    with pytest.raises(StationError, match="--n must be"):
        choose_reference_poses(cal, 41)


def test_thresholds_and_verdicts():
    cal = truth_calibration()
    limits = thresholds(cal)
    assert (limits.watch_mm, limits.recalibrate_mm) == (0.02, 0.04)
    assert [verdict(v, limits) for v in (0.01, 0.02, 0.03, 0.05)] == [
        "ok", "ok", "watch", "recalibrate"]
    assert thresholds(cal, 0.1, 0.2).source == "cell config [check]"
    with pytest.raises(StationError, match="watch"):
        thresholds(cal, 0.3, 0.2)


def test_drift_fault_lengthens_the_links_slowly():
    assert CellFaults.parse("drift=0.3,creep=0.1").drift_mm == 0.3
    with pytest.raises(StationError, match="drift"):
        CellFaults.parse("drift=50")
    truth = make_truth(0, (400.0, -300.0, 0.0), (25.0, 0.0, 45.0), -50.0)
    drift = LinkDrift(truth, 0.3, n_moves=10)
    change = [drift.link_change_mm(k) for k in (0, 5, 9, 20)]
    assert np.all(change[0] == 0) and np.max(change[2]) == pytest.approx(0.3)
    assert 0 < np.max(change[1]) < 0.3 and np.array_equal(change[2], change[3])
    layout = truth.layout
    moved = {layout.names[k] for k in np.flatnonzero(change[2])}
    assert moved == {"d1", "a2", "a3", "d4", "d6"}  # the IRB 120's non-zero link lengths
    q = np.array([[10.0, 20.0, -10.0, 30.0, 40.0, 0.0]])
    assert drift.length_mm(q, 0)[0] == pytest.approx(truth.length_mm(q)[0])
    assert abs(drift.length_mm(q, 9)[0] - truth.length_mm(q)[0]) > 0.05
