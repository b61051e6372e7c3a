"""Opening a collection's session for the setup screen, on threads: a new one (the
sessions folder checked, the plan made, the file created), or a resumed one (read first,
`check_resume`, then continued once the operator said yes).

A new session shows its stages in the `PreparingScreen` dialog as they pass. Each ends in
a message to the screen: `Opened` with the `CollectionRun`, `Resumable` with what
`check_resume` found (the screen asks before anything moves), `NotOpened` when a resume
could not go on. What the session records of its cell, run and identity is built here
from what the screen read off its form (`NewSession`).
"""

from __future__ import annotations

import datetime as dt
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from textual.message import Message

from station import run as steps
from station.tui.screen_worker import ScreenWorker
from station.tui.sessions import check_writable, new_session_path, remember, state_dir

if TYPE_CHECKING:
    from station.config.cell import CellConfig
    from station.config.session import SessionConfig
    from station.tui.screens.preparing import PreparingScreen

IDENTITY_ENTRIES = ("robot_serial", "sensor_serial", "sensor_model", "indicator_serial")


@dataclass(frozen=True)
class NewSession:
    """What a new session is made of, read on the UI thread."""

    config: CellConfig  # with the form's corrections
    n_poses: int
    operator: str
    entries: Mapping[str, str]  # the form's IDENTITY_ENTRIES
    robotware: object  # the controller's RobotWare version as connected
    sim: steps.SimRequest | None  # the virtual cell the app runs (None: a real cell)
    attended: bool
    seed: int
    sessions_dir: Path
    state_dir: Path | None  # where the recent-sessions list is kept (None: the default)


def session_identity(new: NewSession) -> dict:
    """The session identity: the cell's ([identity], devices) with the form's entries."""
    config = new.config
    ident = steps.cell_identity(config, config.register_map(), controller_url=config.rws.url,
                                robotware=new.robotware)
    ident["robot"]["serial"] = new.entries["robot_serial"]
    ident["sensor"]["serial"] = new.entries["sensor_serial"]
    ident["sensor"]["model"] = new.entries["sensor_model"] or ident["sensor"]["model"]
    ident["indicator"]["serial"] = new.entries["indicator_serial"]
    ident["operator"] = new.operator
    return ident


def session_config(new: NewSession) -> SessionConfig:
    """What the new session records of its cell and run."""
    sim = None if new.sim is None else steps.sim_run(new.config, new.sim)
    return steps.new_session_config(new.config, sim, attended=new.attended)


class SessionOpener(ScreenWorker):
    """The setup screen's session threads (module docstring)."""

    class Opened(Message, bubble=False):
        def __init__(self, run: steps.CollectionRun, dialog: PreparingScreen | None) -> None:
            super().__init__()
            self.run, self.dialog = run, dialog

    class Resumable(Message, bubble=False):
        def __init__(self, check: steps.ResumeCheck) -> None:
            super().__init__()
            self.check = check

    class NotOpened(Message, bubble=False):
        """Nothing was opened (the reason was a notice)."""

    def new(self, new: NewSession, dialog: PreparingScreen, devices: steps.Devices) -> None:
        """Make the plan and create the session on `devices`, its stages on `dialog`."""
        self.in_thread(lambda: self._new(new, dialog, devices), group="setup")

    def check(self, path: Path, cell: CellConfig, sim: steps.SimRequest | None) -> None:
        self.in_thread(lambda: self._check(path, cell, sim), group="setup")

    def resume(self, check: steps.ResumeCheck, devices: steps.Devices, *, attended: bool,
               state: Path | None) -> None:
        self.in_thread(lambda: self._resume(check, devices, attended, state), group="setup")

    def _new(self, new: NewSession, dialog: PreparingScreen, devices: steps.Devices) -> None:
        app = self.screen.app
        try:
            app.call_from_thread(dialog.begin, "the sessions folder can be written")
            check_writable(new.sessions_dir)
            plan = steps.cell_plan(new.config, steps.PlanRequest(
                n_poses=new.n_poses, seed=new.seed, compare_random=False),
                progress=lambda stage, text: app.call_from_thread(
                    dialog.plan_stage, stage, text)).joints_deg
            stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
            path = new_session_path(new.sessions_dir, new.config.name,
                                    new.entries["robot_serial"], stamp)
            app.call_from_thread(dialog.begin, f"opening {path.name}")
            run = steps.CollectionRun.new(path, session_config(new), session_identity(new),
                                          plan, devices)
            remember(state_dir(new.state_dir), run.path)
        except Exception as exc:  # StationError or not: said on the dialog, the app stays
            app.call_from_thread(dialog.failed, f"cannot start: {exc}")
            self.notice(f"cannot start: {exc}", severity="error", timeout=10)
            return
        self.post(SessionOpener.Opened(run, dialog))

    def _check(self, path: Path, cell: CellConfig, sim: steps.SimRequest | None) -> None:
        try:
            check = steps.check_resume(path, cell=cell, sim=sim)
        except Exception as exc:  # StationError or not: said, the app stays
            self.notice(f"cannot resume: {exc}", severity="error", timeout=10)
            self.post(SessionOpener.NotOpened())
            return
        self.post(SessionOpener.Resumable(check))

    def _resume(self, check: steps.ResumeCheck, devices: steps.Devices, attended: bool,
                state: Path | None) -> None:
        try:
            run = steps.CollectionRun.resume(check, devices, attended=attended)
            remember(state_dir(state), run.path)
        except Exception as exc:  # StationError or not: said, the app stays
            self.notice(f"cannot resume: {exc}", severity="error", timeout=10)
            self.post(SessionOpener.NotOpened())
            return
        self.post(SessionOpener.Opened(run, None))
