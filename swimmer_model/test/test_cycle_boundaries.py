"""Cycle starts from setpoint phases: exact, whatever the tick falls on."""

import math

import numpy as np
import pytest

from swimmer_model.analysis.cycle_boundaries import CycleBoundaries


def test_cycle_starts_are_recovered_between_generator_ticks():
    frequency, rate = 0.3, 50.0  # Hz: a cycle is 166.67 ticks, so ticks never align
    boundaries = CycleBoundaries()
    for tick in range(1, 2000):
        t = 10.0 + tick / rate
        s = 2 * math.pi * frequency * (t - 10.0)
        boundaries.add(t, s % (2 * math.pi), int(s // (2 * math.pi)), 'wave-1')
    starts = np.array(boundaries.times[1:])
    expected = 10.0 + np.arange(1, starts.size + 1) / frequency
    np.testing.assert_allclose(starts, expected, atol=1e-9)
    # The first tick of each cycle came up to 20 ms later than the start it reports.
    assert boundaries.cycles[boundaries.at(expected[3] + 1e-6)].key == (4, 'wave-1')
    assert boundaries.cycles[boundaries.at(expected[3] - 1e-6)].key == (3, 'wave-1')
    assert all(c.frequencies == [pytest.approx(frequency)] for c in boundaries.cycles)


def test_a_new_gait_starts_at_its_first_setpoint_and_late_setpoints_are_ignored():
    boundaries = CycleBoundaries()
    boundaries.add(1.00, 6.2, 7, 'a-1')
    boundaries.add(1.02, 0.0, 0, 'b-2')  # a new gait: phase 0 at its first tick
    assert boundaries.times[-1] == pytest.approx(1.02)
    boundaries.add(0.50, 0.1, 1, 'b-2')  # out of order: ignored
    assert boundaries.keys == [(7, 'a-1'), (0, 'b-2')]
    assert boundaries.cycles[boundaries.at(1.01)].key == (7, 'a-1')
    assert boundaries.at(0.9) is None
