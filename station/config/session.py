"""What a session records about its cell and its run, as one typed object.

Every front end writes a `SessionConfig` into a session's `config` dataset and every
consumer (resume, identify, certify, the TUI) reads it back with `SessionConfig.from_json`.
The layout written is the CLI's since its first version, plus `station_version` and
`purpose`:

    {"cell": CellConfig.to_json(), "sim": {"seed", "faults", "time_scale"} | null,
     "mode": "attended" | "unattended", "plan_file": str, "collect": CollectSettings,
     "station_version": str, "purpose": "calibration" | ...}

`from_json` also reads the layouts written before it existed:
  - "cli": the layout above without `station_version`/`purpose` (`station collect`,
    `station run`, recordings/sim_irb120_seed0.h5);
  - "tui-flat": the TUI's, the cell configuration itself at the top level (no sim
    settings, no mode: whether it ran on the virtual cell is not recorded);
  - "import": `station import`'s `{"source": {...}}` (no cell: recordings/robotcali_120.h5);
  - "empty": anything else without a cell.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from station import session as session_store  # lazy (PEP 562): h5py when a session is read
from station.collect.settings import CollectSettings
from station.config.cell import CellConfig, config_from_json, section_from_json
from station.errors import StationError

MODES = ("attended", "unattended")
LAYOUTS = ("run", "cli", "tui-flat", "import", "empty")


@dataclass(frozen=True)
class SimRun:
    """The virtual cell a session ran on: its seed, injected faults and time scale."""

    seed: int = 0
    faults: str = ""
    time_scale: float = 1.0

    def to_json(self) -> dict[str, Any]:
        return {"seed": int(self.seed), "faults": str(self.faults),
                "time_scale": float(self.time_scale)}

    @classmethod
    def from_json(cls, doc: Any, where: str) -> SimRun:
        if not isinstance(doc, dict):
            raise StationError(f"{where}: sim settings are not a mapping")
        try:
            return cls(seed=int(doc.get("seed", 0)), faults=str(doc.get("faults") or ""),
                       time_scale=float(doc.get("time_scale") or 1.0))
        except (TypeError, ValueError) as exc:
            raise StationError(f"{where}: sim settings: {exc}") from None


@dataclass(frozen=True)
class SessionConfig:
    """A session's cell and run (module docstring). `cell` None: data from elsewhere."""

    cell: CellConfig | None = None
    sim: SimRun | None = None  # None: a real cell (or, layout "tui-flat", not recorded)
    mode: str = ""  # "attended" | "unattended"; "" = not recorded
    plan_file: str = ""
    collect: CollectSettings | None = None  # the procedure's settings as run (time-scaled)
    station_version: str = ""
    purpose: str = "calibration"
    source: dict[str, Any] | None = None  # imports: where the poses came from
    layout: str = "run"  # which layout it was read from (not written)

    def __post_init__(self) -> None:
        if self.mode not in ("", *MODES):
            raise StationError(f"session mode {self.mode!r}: choose attended or unattended")

    @property
    def records_sim(self) -> bool:
        """True when the file says whether it ran on the virtual cell (not the TUI's old
        flat layout, nor imports)."""
        return self.layout in ("run", "cli")

    @property
    def attended(self) -> bool:
        return self.mode == "attended"

    def to_json(self) -> dict[str, Any]:
        """The layout written into new sessions (module docstring)."""
        if self.cell is None and self.source is not None:
            return {"source": dict(self.source)}
        doc: dict[str, Any] = {
            "cell": None if self.cell is None else self.cell.to_json(),
            "sim": None if self.sim is None else self.sim.to_json(),
            "mode": self.mode,
            "plan_file": self.plan_file,
            "collect": None if self.collect is None else settings_json(self.collect),
            "station_version": self.station_version,
            "purpose": self.purpose,
        }
        if self.source is not None:
            doc["source"] = dict(self.source)
        return doc

    @classmethod
    def from_json(cls, doc: Any, where: str = "session") -> SessionConfig:
        """Read any layout written so far (module docstring); StationError naming `where`."""
        if not isinstance(doc, dict):
            raise StationError(f"{where}: the stored configuration is not a mapping")
        source = doc.get("source") if isinstance(doc.get("source"), dict) else None
        if isinstance(doc.get("cell"), dict):
            layout = "run" if "station_version" in doc else "cli"
            cell = config_from_json(doc["cell"], f"{where}: stored cell configuration")
            sim = None if not doc.get("sim") else SimRun.from_json(doc["sim"], where)
            collect = doc.get("collect")
            mode = str(doc.get("mode") or "")
            if mode not in ("", *MODES):
                raise StationError(f"{where}: stored mode {mode!r} is neither attended nor "
                                   f"unattended")
            return cls(
                cell=cell, sim=sim, mode=mode, plan_file=str(doc.get("plan_file") or ""),
                collect=None if not collect else section_from_json(
                    f"{where}: stored", "collect", CollectSettings, collect),
                station_version=str(doc.get("station_version") or ""),
                purpose=str(doc.get("purpose") or "calibration"), source=source, layout=layout)
        if isinstance(doc.get("geometry"), dict):  # the TUI's flat layout: the cell itself
            cell = config_from_json(doc, f"{where}: stored cell configuration")
            return cls(cell=cell, collect=cell.collect_settings(), layout="tui-flat")
        if source is not None:
            return cls(source=source, layout="import")
        return cls(layout="empty")


def settings_json(settings: Any) -> dict[str, Any]:
    """A settings dataclass as JSON (tuples as lists)."""
    return {k: (list(v) if isinstance(v, tuple) else v)
            for k, v in dataclasses.asdict(settings).items()}


def read_session_config(path: Any) -> SessionConfig:
    """The `SessionConfig` of the session file at `path` (read-only)."""
    return SessionConfig.from_json(session_store.read_session(path).config, str(path))
