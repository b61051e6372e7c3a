"""Virtual-cell faults of the cable reading: gross blocks and a creeping cable zero."""

from __future__ import annotations

import numpy as np
import pytest

from station.errors import StationError
from station.sim import CellFaults, MotionSettings, SimSettings, VirtualCell
from station.sim.reading_faults import BLOCK_ROWS, GROSS_MM, ReadingFaults


def test_fault_spec_parses_gross_and_creep():
    faults = CellFaults.parse("crc=0.1,gross=0.2,creep=0.3")
    assert faults.gross == 0.2 and faults.creep_mm == 0.3
    assert faults.indicator == "crc=0.1"
    assert CellFaults.parse(str(faults)) == faults
    for bad in ("gross=0.9", "gross=-0.1", "gross=x", "creep=nan", "creep=1e6"):
        with pytest.raises(StationError):
            CellFaults.parse(bad)


@pytest.mark.parametrize("seed", range(5))
def test_gross_blocks_cover_the_fraction_in_separate_blocks(seed):
    faults = ReadingFaults(0.2, 0.0, 132, seed)
    bad = np.array([faults.gross_mm(k) != 0.0 for k in range(132)])
    assert bad.sum() == round(0.2 * 132)
    for a, b in zip(faults.blocks, faults.blocks[1:], strict=False):
        assert b.first > a.last + 1  # a good pose between two blocks
    for block in faults.blocks:
        assert BLOCK_ROWS[0] <= block.last - block.first + 1 <= BLOCK_ROWS[1] + BLOCK_ROWS[0]
        assert GROSS_MM[0] <= abs(block.offset_mm) <= GROSS_MM[1]
        assert block.last < 132
    again = ReadingFaults(0.2, 0.0, 132, seed)
    assert again.blocks == faults.blocks


def test_creep_rises_to_its_size_at_the_last_pose_and_stays():
    faults = ReadingFaults(0.0, 0.3, 120, 0)
    creep = np.array([faults.creep_at_mm(k) for k in range(-1, 130)])
    assert creep[0] == 0.0 and creep[1] == 0.0  # before any move, and at the first pose
    assert faults.creep_at_mm(119) == pytest.approx(0.3)
    assert faults.creep_at_mm(125) == pytest.approx(0.3)
    assert np.all(np.diff(creep) >= 0)
    assert faults.creep_at_mm(60) > 0.5 * 0.3  # a warm-up: fast first, then levelling off
    assert not ReadingFaults(0.0, 0.0, 120, 0).active


def test_the_indicator_serves_the_faulty_reading_at_each_move():
    settings = SimSettings(seed=1, length_noise_mm=0.0, n_poses=12,
                           faults=CellFaults.parse("gross=0.5,creep=0.2"),
                           motion=MotionSettings(time_scale=0.001, vibration_deg=0.0))
    cell = VirtualCell(settings)
    rng = np.random.default_rng(0)
    for k in range(12):
        target = rng.uniform(-30, 30, 6)
        cell.motion.move(target, wait=True)
        true = float(cell.truth.length_mm(target)[0])
        expected = cell.reading_faults.gross_mm(k) + cell.reading_faults.creep_at_mm(k)
        assert cell.indicator_length_mm() == pytest.approx(true + expected, abs=1e-9)
        assert cell.reading_fault_mm_at(cell.motion.moves[-1].end_wall_s + 1e-6) == \
            pytest.approx(expected)
    assert sum(b.last - b.first + 1 for b in cell.reading_faults.blocks) == 6
