"""Per-cycle modulation of the running 3-link gait (what the steering node sends): applied at
its cycle's start and blended over it, or refused whole with the reason (never distorted)."""

import math
from pathlib import Path

import numpy as np
import pytest

from swimmer_model.config.gait_limits import check_steering
from swimmer_model.config.robot import load_robot
from swimmer_model.gait_generator.schedule import GaitSchedule
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.gaits.modulated import HarmonicCoefficients, ModulatedHarmonic
from swimmer_model.gaits.values import GaitRefused, GaitSpec, GaitState, Modulation

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
RATE = 50.0  # Hz, the generator's default tick
FREQUENCY = 0.5  # Hz: 2 s cycles, 100 setpoints each


@pytest.fixture
def robot():
    return load_robot(CONFIG / 'robot_3link.yaml')  # joints within +-1.2 rad, 6 rad/s


def started(robot, **changes):
    values = dict(family='harmonic_3link', amplitude=0.78, phase=1.2, frequency=FREQUENCY)
    values.update(changes)
    schedule = GaitSchedule(robot, source='run-1')
    gait_id = schedule.start(GaitSpec(**values))
    return schedule, gait_id


def steps(schedule, t0, t1):
    times = np.arange(round(t0 * RATE), round(t1 * RATE)) / RATE
    return times, [schedule.step(t) for t in times]


def test_a_modulation_is_blended_over_its_cycle_then_runs_exactly(robot):
    schedule, gait_id = started(robot)
    _, before = steps(schedule, 0.0, 2.5)  # ramp-in cycle 0, into cycle 1
    schedule.modulate(Modulation(gait_id, 2, 0.78, -1.2, 0.3))  # cycle 2: offset, reversed
    times, after = steps(schedule, 2.5, 8.0)
    theta = np.array([p.position for p in before + after])
    rate = np.array([p.velocity for p in before + after])
    # Phase-continuous: no setpoint-to-setpoint jump beyond what the joint rates explain.
    assert np.max(np.abs(np.diff(theta, axis=0))) < 1.05 * np.max(np.abs(rate)) / RATE
    assert np.max(np.abs(rate)) <= 6.0  # within the rate limit through the blend
    # From cycle 3 on: exactly the new gait, theta = 0.3 + 0.78 cos(w t -/+ (-1.2)/2).
    later = times >= 3 / FREQUENCY
    s = 2 * math.pi * FREQUENCY * times[later, None]
    expected = 0.3 + 0.78 * np.cos(s + np.array([0.6, -0.6]))
    assert theta[len(before) :][later] == pytest.approx(expected, abs=1e-9)
    # The setpoints' gait is the current cycle's: unmodulated in cycle 1, modulated from 2.
    assert before[-1].cycle == 1 and before[-1].spec.offset == 0.0
    cycle_2 = next(p for p in after if p.cycle == 2)
    assert (cycle_2.spec.offset, cycle_2.spec.phase) == (0.3, -1.2)


@pytest.mark.parametrize(
    ('modulation', 'words'),
    [
        (Modulation('run-1/harmonic_3link-1', 1, 0.78, 1.2, 0.1), 'cycle 1 is already running'),
        (Modulation('run-1/harmonic_3link-1', 0, 0.78, 1.2, 0.1), 'already running'),
        (Modulation('run-2/harmonic_3link-1', 2, 0.78, 1.2, 0.1), 'the running gait is'),
        (Modulation('run-1/harmonic_3link-1', 2, 0.78, math.nan, 0.1), 'must be finite'),
        (Modulation('run-1/harmonic_3link-1', 2, 0.78, 1.2, math.inf), 'must be finite'),
        # 0.78 + 0.5 = 1.28 rad: beyond the joints' 1.2 rad
        (Modulation('run-1/harmonic_3link-1', 2, 0.78, 1.2, 0.5), 'beyond its limits'),
        (Modulation('run-1/harmonic_3link-1', 2, -0.1, 1.2, 0.0), 'negative'),
    ],
)
def test_refused_modulations_leave_the_gait_untouched(robot, modulation, words):
    schedule, gait_id = started(robot)
    reference, _ = started(robot)
    steps(schedule, 0.0, 2.5)  # in cycle 1
    _, expected = steps(reference, 0.0, 8.0)
    with pytest.raises(GaitRefused, match=words):
        schedule.modulate(modulation)
    _, points = steps(schedule, 2.5, 8.0)
    theta = np.array([p.position for p in points])
    assert theta == pytest.approx(np.array([p.position for p in expected[125:]]), abs=0.0)
    assert all(p.spec.offset == 0.0 for p in points)


def test_a_reversal_whose_blend_would_exceed_the_rate_limit_is_refused(robot):
    # At 1 Hz the steady gait peaks at 2 pi 0.78 = 4.90 rad/s (allowed, 6 rad/s), but
    # reversing the phase within one cycle adds the phase's own rate: over 6 rad/s.
    schedule, gait_id = started(robot, frequency=1.0)
    steps(schedule, 0.0, 1.5)
    with pytest.raises(GaitRefused, match=r'would move at 6\.\d+ rad/s, beyond its rate limit'):
        schedule.modulate(Modulation(gait_id, 2, 0.78, -1.2, 0.0))
    schedule.modulate(Modulation(gait_id, 2, 0.78, 1.2, 0.2))  # an offset alone is fine
    with pytest.raises(GaitRefused, match='rate limit'):
        check_steering(GaitSpec('harmonic_3link', 0.78, 1.0, 1.2), robot, 0.3)
    check_steering(GaitSpec('harmonic_3link', 0.78, 0.7, 1.2), robot, 0.3)  # 0.7 Hz: steerable


def test_a_later_modulation_replaces_an_earlier_one_for_the_same_cycle_not_an_earlier_cycle(
    robot,
):
    schedule, gait_id = started(robot)
    steps(schedule, 0.0, 2.5)
    schedule.modulate(Modulation(gait_id, 3, 0.78, 1.2, 0.1))
    schedule.modulate(Modulation(gait_id, 3, 0.78, 1.2, -0.1))  # replaces it
    with pytest.raises(GaitRefused, match='before cycle 3 already modulated'):
        schedule.modulate(Modulation(gait_id, 2, 0.78, 1.2, 0.2))
    _, points = steps(schedule, 2.5, 10.0)
    assert {p.spec.offset for p in points if p.cycle == 4} == {-0.1}


def test_stop_ramps_out_from_its_cycle_then_idle(robot):
    schedule, gait_id = started(robot)
    steps(schedule, 0.0, 2.5)
    schedule.modulate(Modulation(gait_id, 3, 0.0, 0.0, 0.0, stop=True))
    times, points = steps(schedule, 2.5, 12.0)
    states = {p.cycle: p.state for p in points if p.gait_id}
    assert states[2] == GaitState.RUNNING and states[3] == GaitState.RAMP_OUT
    idle = [t for t, p in zip(times, points, strict=True) if p.state == GaitState.IDLE]
    assert idle[0] == pytest.approx(4 / FREQUENCY, abs=1.5 / RATE)  # after cycle 3's ramp
    assert np.max(np.abs(points[-1].position)) == 0.0


def test_a_gaits_coefficients_are_the_3link_shapes_and_only_its():
    spec = GaitSpec('harmonic_3link', amplitude=0.78, phase=1.2, offset=0.1)
    coefficients = spec.coefficients()
    assert coefficients == HarmonicCoefficients((0.78, 0.78), (-0.6, 0.6), (0.1, 0.1))
    shape = ThreeLinkHarmonic(0.78, 1.2, 0.1)
    s = np.linspace(0.0, 2 * math.pi, 17)
    modulated = ModulatedHarmonic(coefficients, 1.0)
    np.testing.assert_allclose(modulated.theta(s), shape.theta(s), atol=1e-12)
    with pytest.raises(GaitRefused, match='travelling_wave'):
        GaitSpec('travelling_wave', amplitude=0.3, phase=1.0).coefficients()
