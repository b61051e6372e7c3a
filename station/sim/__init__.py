"""The virtual cell: hidden true kinematics, timed motion with ring-down, and the fakes.

    from station.sim import VirtualCell, SimSettings
    with VirtualCell(SimSettings(seed=3)) as cell:     # indicator pty, RWS, (EGM)
        cell.device_path, cell.rws_url, cell.truth

Runtime code imports this only for `--sim`; see truth.py, motion.py, cell.py.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from drivers.lazy_face import lazy_face

if TYPE_CHECKING:
    from station.sim.cell import HOME_DEG, CellFaults, SimSettings, VirtualCell, quantize
    from station.sim.motion import Motion, MotionSettings, Move
    from station.sim.truth import CellTruth, make_truth

_EXPORTS = {
    "HOME_DEG": "cell",
    "CellFaults": "cell",
    "SimSettings": "cell",
    "VirtualCell": "cell",
    "quantize": "cell",
    "Motion": "motion",
    "MotionSettings": "motion",
    "Move": "motion",
    "CellTruth": "truth",
    "make_truth": "truth",
}

__all__ = [
    "HOME_DEG",
    "CellFaults",
    "CellTruth",
    "Motion",
    "MotionSettings",
    "Move",
    "SimSettings",
    "VirtualCell",
    "make_truth",
    "quantize",
]

__getattr__, __dir__ = lazy_face(__name__, _EXPORTS)
