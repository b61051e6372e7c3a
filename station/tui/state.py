"""What the operator TUI carries from one screen to the next (no widgets, no I/O).

The screens are front ends: setup fills in the configuration and the connected devices,
collection fills in the session file, identification the calibration, the certificate
screen the certificate paths. Each screen reads what the ones before it left here, so a
screen can also be entered directly (resume a session, identify an existing one).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any


@dataclass
class TuiOptions:
    """Command-line options of `station tui`."""

    sim: bool = False
    seed: int = 0
    config_path: Path | None = None
    sessions_dir: Path = Path("sessions")
    time_scale: float | None = None  # sim: None = the config's (or 1.0)
    plan_poses: int | None = None  # override the plan size (sim demos, tests)
    state_dir: Path | None = None  # recent-sessions list; None = $XDG_STATE_HOME/station
    attended: bool = False  # start in attended mode (the operator reviews every pose)
    faults: str | None = None  # sim: the virtual cell's faults (None: the config's [sim])
    sim_poses: int | None = None  # sim: the poses its faults unfold over (None: plan size)
    frozen_clock: bool = False  # snapshots: no wall-clock figures on screen, fixed issue time


@dataclass
class StationState:
    """The run's shared state: configuration, devices, session, calibration, certificate."""

    options: TuiOptions = field(default_factory=TuiOptions)
    config: Any = None  # station.config.cell.CellConfig once loaded
    devices: Any = None  # station.tui.devices.Devices once connected
    cell: Any = None  # station.sim.VirtualCell with --sim
    session_path: Path | None = None
    resume: bool = False  # the session at session_path is continued, not created
    calibration: Any = None  # station.model.calibration.Calibration
    calibration_path: Path | None = None
    identify_settings: Any = None  # station.identify.calibrate.Settings used
    validation: dict | None = None  # V.json's content of a validation of `calibration`
    validation_path: Path | None = None  # that V.json
    certificate: Any = None  # station.certificate.certify.Issued
    compensation_dir: Path | None = None  # where the compensation screen last wrote
    operator: str = ""

    def new_calibration(self, calibration: Any, path: Path | None, settings: Any) -> None:
        """A calibration was identified (or opened): what was made of the one before it
        (validation, certificate, compensation) no longer applies."""
        self.calibration, self.calibration_path = calibration, path
        self.identify_settings = settings
        self.validation = self.validation_path = None
        self.certificate = None
        self.compensation_dir = None
