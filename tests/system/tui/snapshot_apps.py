"""The screens of the job after the collection (issue 25), each set up with fixed data for
snapshots and for the check that nothing is cut at the screen's edge (no tests here).

Every factory takes the test's tmp_path and monkeypatch and returns the app and the
coroutine that brings the screen to the state shown. Deterministic by construction:
fixed calibration and figures, files under tmp_path named relative to it (the tests run
there), a registry of fixed entries, the frozen clock.
"""

from __future__ import annotations

import dataclasses
import shutil
from collections.abc import Awaitable, Callable
from pathlib import Path
from typing import Any

import numpy as np

from station.certificate.certify import Issued
from station.certificate.verdict import judge
from station.config.cell import load_config
from station.registry import Registry, resolve
from station.tui.app import StationApp
from station.tui.state import TuiOptions
from tests.compensation import write_truth_calibration
from tests.conftest import RECORDINGS

Factory = Callable[[Path, Any], tuple[StationApp, Callable[[Any], Awaitable[None]]]]
SESSION = Path("20260105-103000_virtual-irb-120-cell_virtual-0.h5")
STEM = SESSION.stem

VALIDATION = {
    "n_poses": 30, "session_path": f"{STEM}.validation.h5", "calibration_digest": "0" * 64,
    "uncompensated": {"rmse_mm": 0.8123, "mean_abs_mm": 0.6542, "max_mm": 1.9021,
                      "repeatability_mm": 0.0101},
    "compensated": {"rmse_mm": 0.0061, "mean_abs_mm": 0.0049, "max_mm": 0.0142,
                    "repeatability_mm": 0.0098},
    "truth_3d_mm": {"uncompensated": {"rmse_mm": 1.1032}, "compensated": {"rmse_mm": 0.0052}},
}

# the adequacy test of the calibration certified (station.identify.adequacy), as it held
ADEQUACY = {"chi2_per_dof": 1.08, "adequate": True, "residual_sigma_mm": 0.0112,
            "message": "the model explains the data: residual 0.0112 mm against 0.0108 mm of "
                       "measurement noise (chi2/dof 1.08 <= 2)"}


async def settle(pilot) -> None:
    await pilot.app.workers.wait_for_complete()
    await pilot.pause()
    await pilot.pause()


def base_app(tmp_path: Path, monkeypatch, first_screen: Callable[[], Any],
             calibration: Any = None) -> StationApp:
    """An app on the virtual cell's configuration (no cell started), in tmp_path, with a
    session, a calibration (the snapshot tests' fixed one unless given) and its file."""
    from tests.system.tui.test_tui_snapshots import robotcali_calibration

    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("STATION_REGISTRY", str(tmp_path / "registry.sqlite"))
    shutil.copy(RECORDINGS / "robotcali_120.h5", SESSION)
    options = TuiOptions(frozen_clock=True, sessions_dir=Path("sessions"),
                         state_dir=Path("state"))
    app = StationApp(load_config(None), options, first_screen=first_screen)
    app.state.session_path = SESSION
    app.state.calibration = calibration or robotcali_calibration.__wrapped__()
    app.state.calibration_path = Path(f"{STEM}.calibration.json")
    return app


def rules(validation: dict | None) -> dict[str, Any]:
    """The verdict's rules as the certificate records them (station.certificate.verdict)."""
    identity = {"robot": {"serial": "virtual-0", "controller": "virtual IRC5"},
                "sensor": {"serial": "virtual-0"}, "operator": "A. Operator"}
    judged = judge(identity, {"start_utc": "2026-01-05T10:30:00Z"}, [], 0.0113, 0.3,
                   validation, ADEQUACY)
    return {"threshold_mm": 0.3, "value_mm": 0.0113, **judged}


def issued(validation: dict | None) -> Issued:
    out = Path(f"{STEM}.certificate")
    return Issued(out / "certificate.json", out / "certificate.pdf", {
        "certificate_id": "SC-20260101-0123456789", "acceptance": rules(validation)},
        registry_shown="registry.sqlite, entry 7", registry_id=7)


# -- the screens ------------------------------------------------------------------------------

def identify_hub(tmp_path, monkeypatch):
    """Identification after a run: the steps line and their keys."""
    from station.tui.screens.identify import IdentifyScreen

    return base_app(tmp_path, monkeypatch, IdentifyScreen), settle


def certificate_pass(tmp_path, monkeypatch):
    from station.tui.screens.certificate import CertificateScreen

    app = base_app(tmp_path, monkeypatch, CertificateScreen)
    app.state.validation = VALIDATION
    app.state.validation_path = Path(f"{STEM}.validation.json")
    app.state.certificate = issued(VALIDATION)
    return app, settle


def certificate_incomplete(tmp_path, monkeypatch):
    """No validation: every rule shown, and what to do about the missing one."""
    from station.tui.screens.certificate import CertificateScreen

    app = base_app(tmp_path, monkeypatch, CertificateScreen)
    app.state.certificate = issued(None)
    return app, settle


def certificate_before(tmp_path, monkeypatch):
    """Before writing: what goes in, and that a PASS needs a validation."""
    from station.tui.screens.certificate import CertificateScreen

    return base_app(tmp_path, monkeypatch, CertificateScreen), settle


def validation_result(tmp_path, monkeypatch):
    from station.tui.screens.validate import ValidationScreen

    app = base_app(tmp_path, monkeypatch, ValidationScreen)
    app.state.validation = VALIDATION
    app.state.validation_path = Path(f"{STEM}.validation.json")
    return app, settle


TARGETS = ("name,q1,q2,q3,q4,q5,q6\nhome,0,0,0,0,30,0\nweld_1,10,20,-30,40,-50,60\n"
           "weld_2,-35.5,15.25,10,5,-40,120\nfar,0,0,0,0,30,500\n")


def compensation_preview(tmp_path, monkeypatch):
    """A TARGETS.csv previewed with the hook as TCP: corrections, envelope, a target
    outside the joint limits with its reason."""
    from station.tui.screens.compensate import CompensationScreen
    from tests.system.validate.test_validate_cli import _envelope

    app = base_app(tmp_path, monkeypatch, CompensationScreen)
    write_truth_calibration(tmp_path / app.state.calibration_path, seed=0,
                            envelope=_envelope())
    (tmp_path / "targets.csv").write_text(TARGETS, encoding="utf-8")

    async def previewed(pilot):
        await pilot.pause()
        screen = pilot.app.screen
        screen.query_one("#targets-path").value = "targets.csv"
        screen.action_preview()
        await settle(pilot)

    return app, previewed


def history_checked(tmp_path, monkeypatch):
    """The robot's history (fixed entries) after a drift check that said watch."""
    from station.tui.screens.history import HistoryScreen

    app = base_app(tmp_path, monkeypatch, HistoryScreen)
    digest = "4de07d79c249" + "0" * 52
    entries = [
        ("certificate", "2026-01-05T11:02:10Z", "PASS", 0.0113, "SC-20260105-5506B47E82"),
        ("check", "2026-02-02T07:45:00Z", "ok", 0.0091, None),
        ("check", "2026-03-02T07:45:00Z", "ok", 0.0160, None),
        ("certificate", "2026-03-09T09:15:41Z", "INCOMPLETE", 0.0121, "SC-20260309-9A1C44F0D2"),
        ("check", "2026-04-06T07:45:00Z", "watch", 0.0311, None),
    ]
    with Registry.open(resolve(None)) as registry:
        for kind, when, verdict, rmse, cert_id in entries:
            registry.record({
                "kind": kind, "recorded_utc": when, "measured_utc": when,
                "robot_serial": "virtual-0", "controller": "virtual IRC5",
                "method": "ukf-slm", "model": "cartesian", "verdict": verdict,
                "rmse_mm": rmse, "max_mm": 2.5 * rmse, "threshold_mm": 0.3 if cert_id else 0.0452,
                "certificate_id": cert_id,
                "calibration_digest": digest if kind == "check" or verdict == "PASS"
                else "9" * 64,
                "station_version": "test",
                "detail": {"n_poses": 10 if kind == "check" else 120,
                           "thresholds_mm": {"watch": 0.0226, "recalibrate": 0.0452}}}, [])
    result = {"verdict": "watch", "n_poses": 10, "n_planned": 10, "rmse_mm": 0.0311,
              "max_mm": 0.0778, "thresholds_mm": {"watch": 0.0226, "recalibrate": 0.0452},
              "calibration_digest": digest, "session_path": "sessions/checks/"
              "20260406-074500_virtual-0.check.h5", "registry_entry": 5}

    async def checked(pilot):
        await settle(pilot)
        pilot.app.screen.checking = True  # as if a check had just run: its result shown
        pilot.app.screen._checked(result)
        await settle(pilot)

    return app, checked


def resume_question(tmp_path, monkeypatch):
    """The question before a resumed session moves the robot."""
    from station.tui.screens.resume_confirm import ResumeConfirmScreen
    from station.tui.screens.setup import SetupScreen

    @dataclasses.dataclass
    class Check:  # what ResumeConfirmScreen reads of station.run.collection.ResumeCheck
        path: Path
        plan_joints_deg: np.ndarray
        todo: tuple[int, ...]
        n_done: int

    plan = np.round(np.linspace([-40, -20, 10, -60, 30, -90], [40, 30, 40, 60, 90, 90], 120), 2)
    check = Check(SESSION, plan, tuple(range(22, 120)), 22)
    untested_setup(monkeypatch)
    app = base_app(tmp_path, monkeypatch, SetupScreen)

    async def asked(pilot):
        await pilot.pause()
        await pilot.app.push_screen(ResumeConfirmScreen(check, attended=False))
        await pilot.pause()

    return app, asked


def untested_setup(monkeypatch) -> None:
    """The setup screen below a dialog without its device test: what the test finds (the
    error texts, EGM's port) depends on the machine and its timing, not on the dialog."""
    from station.tui.screens.setup import SetupScreen

    monkeypatch.setattr(SetupScreen, "check_devices", lambda self, announce=False: None)


def preparing_plan(tmp_path, monkeypatch):
    """The plan being made: its stages as they pass."""
    from station.tui.screens.preparing import PreparingScreen
    from station.tui.screens.setup import SetupScreen

    untested_setup(monkeypatch)
    app = base_app(tmp_path, monkeypatch, SetupScreen)

    async def preparing(pilot):
        await pilot.pause()
        dialog = PreparingScreen("Preparing a session of 120 poses", clock=False)
        await pilot.app.push_screen(dialog)
        await pilot.pause()
        dialog.begin("the sessions folder can be written")
        dialog.plan_stage("pool", "4000 random candidate poses inside the workspace, the joint "
                                  "limits and the cable range")
        dialog.plan_stage("base", "the parameters these poses can identify (numerical rank)")
        dialog.plan_stage("choose", "120 poses of the 4000 that determine the 27 parameters "
                                    "best (D-optimal exchange)")
        await pilot.pause()

    return app, preparing


JOB_SCREENS: dict[str, Factory] = {
    "identify_hub": identify_hub,
    "validation_result": validation_result,
    "certificate_before": certificate_before,
    "certificate_pass": certificate_pass,
    "certificate_incomplete": certificate_incomplete,
    "compensation_preview": compensation_preview,
    "history_checked": history_checked,
    "resume_question": resume_question,
    "preparing_plan": preparing_plan,
}
SIZES = {"80x24": (80, 24), "120x40": (120, 40)}
