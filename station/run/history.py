"""A robot's calibration history from the registry: its certificates and drift checks,
newest first, which calibration is current, the drift trend; and rollback (choosing
another certificate as the current calibration). `station history` and the TUI's history
screen read it through the registry's public face (`station.registry.Registry`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from station.config.cell import CellConfig
from station.errors import StationError
from station.registry import Registry
from station.run.certify import registry_location


@dataclass(frozen=True)
class RobotHistory:
    """One robot's entries in the registry, newest first (each as `Registry.entries`
    gives it, `current` included)."""

    robot_serial: str
    registry_shown: str
    entries: list[dict[str, Any]]

    @property
    def current(self) -> dict[str, Any] | None:
        """The robot's current calibration as the registry marks it (station.registry.store:
        the one --make-current chose, else its latest PASS certificate), or None."""
        return next((e for e in self.entries if e["kind"] == "certificate" and e["current"]),
                    None)

    def checks(self) -> list[dict[str, Any]]:
        """The drift checks, oldest first (the trend's order)."""
        return [e for e in reversed(self.entries) if e["kind"] == "check"]

    def trend_mm(self, digest: str | None = None) -> list[float]:
        """The checks' RMS length errors, oldest first; of one calibration when given."""
        return [float(e["rmse_mm"]) for e in self.checks()
                if e["rmse_mm"] is not None and (digest is None
                                                 or e["calibration_digest"] == digest)]


def robot_history(cell: CellConfig, registry: str | None = None,
                  robot_serial: str | None = None) -> RobotHistory:
    """The cell's robot's history (robot_serial None: the cell's [identity] serial)."""
    serial = cell.identity.robot_serial if robot_serial is None else robot_serial
    location = registry_location(registry, cell)
    with Registry.open(location) as reg:
        entries = reg.entries(serial)
    return RobotHistory(serial, location.shown, list(reversed(entries)))


def make_current(cell: CellConfig, entry_id: int, registry: str | None = None
                 ) -> dict[str, Any]:
    """Make certificate `entry_id` its robot's current calibration; the entry.
    StationError if it is a check, or of another robot than the cell's."""
    with Registry.open(registry_location(registry, cell)) as reg:
        entry = reg.entry(entry_id)
        serial = cell.identity.robot_serial
        if serial and entry["robot_serial"] != serial:
            raise StationError(f"registry entry {entry_id} is of robot "
                               f"{entry['robot_serial'] or '(no serial)'}, not of this cell's "
                               f"{serial}")
        return reg.make_current(entry_id)
