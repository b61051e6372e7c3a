"""bench unmodelled's floor: the transmission error alone moves the true hook, by at most
its amplitude times the arm's reach per joint, and a truth without it has no floor."""

from __future__ import annotations

import dataclasses

import numpy as np

from station.benchmarks.unmodelled import unmodelled_mm
from station.model.terms.statics import Loads
from station.sim.errors import RealErrors
from station.sim.truth import make_truth

ANCHOR_MM = np.array([600.0, 0.0, 0.0])
REACH_MM = 700.0  # an IRB 120's hook stays within this of every joint axis
AMPLITUDE_RAD = np.radians(2.5 / 60.0)


def only_gears(amplitude_rad: float) -> RealErrors:
    """A stiff, backlash-free arm whose gears have a transmission error of amplitude_rad."""
    zeros = np.zeros(6)
    return RealErrors(zeros, Loads(masses=None), zeros, 0.0, np.zeros((3, 3)), 0.0, 0.0,
                      transmission_rad=np.full(6, amplitude_rad))


def test_the_floor_is_the_transmission_error_alone():
    geometric = make_truth(3, ANCHOR_MM, np.zeros(3))
    joints_deg = np.random.default_rng(0).uniform(-60.0, 60.0, (50, 6))
    assert np.all(unmodelled_mm(geometric, joints_deg) == 0.0)
    geared = dataclasses.replace(geometric, errors=only_gears(AMPLITUDE_RAD))
    floor = unmodelled_mm(geared, joints_deg)
    assert np.median(floor) > 0.0
    assert floor.max() <= 6 * AMPLITUDE_RAD * REACH_MM
