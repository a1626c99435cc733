"""The gait generator's schedule: ramps, frequency changes, stop, pause, refusals, bookkeeping."""

import math
from pathlib import Path

import numpy as np
import pytest

from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.gait_generator.schedule import GaitSchedule
from swimmer_model.gaits.values import GaitRefused, GaitSpec, GaitState

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
RATE = 50.0  # Hz, the generator's default tick


@pytest.fixture
def robot():
    return load_robot(CONFIG / 'robot_3link.yaml')


def run(schedule: GaitSchedule, t0: float, t1: float, rate: float = RATE):
    times = np.arange(t0, t1, 1.0 / rate)
    return times, [schedule.step(t) for t in times]


def paper_run(**changes) -> GaitSpec:
    values = dict(
        family='harmonic_3link', amplitude=0.78, phase=0.25, frequency=0.5, ramp_cycles=1, cycles=2
    )
    values.update(changes)
    return GaitSpec(**values)


def test_ramp_in_hold_ramp_out_over_whole_cycles_then_idle(robot):
    schedule = GaitSchedule(robot)
    schedule.start(paper_run())
    times, points = run(schedule, 0.0, 9.0)
    states = np.array([p.state for p in points])
    theta = np.array([p.position for p in points])
    # 0.5 Hz: ramp in over [0, 2) s, full amplitude [2, 6) s, ramp out [6, 8) s, then idle.
    assert set(states[times < 1.99]) == {GaitState.RAMP_IN}
    assert set(states[(times > 2.01) & (times < 5.99)]) == {GaitState.RUNNING}
    assert set(states[(times > 6.01) & (times < 7.99)]) == {GaitState.RAMP_OUT}
    assert set(states[times > 8.01]) == {GaitState.IDLE}
    full = theta[(times > 2.0) & (times < 6.0)]
    assert np.abs(full).max() == pytest.approx(0.78, abs=2e-3)
    assert np.abs(theta[0]).max() == 0.0 and np.abs(theta[-1]).max() == 0.0
    # No jump anywhere: steps bounded by the peak rate eps*omega times the tick.
    assert np.abs(np.diff(theta, axis=0)).max() < 0.78 * 2 * math.pi * 0.5 / RATE * 1.05


def test_setpoints_follow_the_papers_gait_at_full_amplitude(robot):
    schedule = GaitSchedule(robot)
    schedule.start(paper_run(cycles=0))
    times, points = run(schedule, 0.0, 4.0)
    t = times[-1]
    omega = 2 * math.pi * 0.5
    expected = [0.78 * math.cos(omega * t - 0.125), 0.78 * math.cos(omega * t + 0.125)]
    np.testing.assert_allclose(points[-1].position, expected, atol=1e-9)
    rate = [
        -0.78 * omega * math.sin(omega * t - 0.125),
        -0.78 * omega * math.sin(omega * t + 0.125),
    ]
    np.testing.assert_allclose(points[-1].velocity, rate, atol=1e-9)


def test_cycle_and_phase_bookkeeping(robot):
    schedule = GaitSchedule(robot)
    schedule.start(paper_run(cycles=0))
    times, points = run(schedule, 0.0, 5.0)
    cycles = np.array([p.cycle for p in points])
    phases = np.array([p.phase for p in points])
    # Away from the exact boundaries, where the accumulated phase may sit either side.
    away = np.abs(times * 0.5 - np.round(times * 0.5)) > 1e-9
    np.testing.assert_array_equal(cycles[away], np.floor(times[away] * 0.5).astype(int))
    assert set(cycles) == {0, 1, 2}
    np.testing.assert_allclose(
        phases[away], np.mod(2 * math.pi * 0.5 * times[away], 2 * math.pi), atol=1e-9
    )
    assert phases.min() >= 0.0 and phases.max() < 2 * math.pi


def test_frequency_change_keeps_phase_and_angles_continuous(robot):
    schedule = GaitSchedule(robot)
    schedule.start(paper_run(cycles=0))
    _, before = run(schedule, 0.0, 3.3)
    schedule.set_frequency(0.25)
    _, after = run(schedule, 3.3, 6.0)
    step_phase = (after[0].phase - before[-1].phase) % (2 * math.pi)
    assert step_phase == pytest.approx(2 * math.pi * 0.25 / RATE, abs=1e-9)
    jump = np.abs(after[0].position - before[-1].position).max()
    assert jump < 0.78 * 2 * math.pi * 0.5 / RATE
    # After the change a cycle takes 4 s: phase advances by pi/2 per second.
    advance = (after[50].phase - after[0].phase) % (2 * math.pi)
    assert advance == pytest.approx(math.pi / 2, abs=1e-9)


def test_stop_ramps_out_from_the_next_cycle_boundary(robot):
    schedule = GaitSchedule(robot)
    schedule.start(paper_run(cycles=0))
    run(schedule, 0.0, 4.5)  # mid third cycle (cycle 2)
    schedule.stop()
    times, points = run(schedule, 4.5, 10.0)
    states = np.array([p.state for p in points])
    assert set(states[times < 5.99]) == {GaitState.RUNNING}  # finishes cycle up to t = 6 s
    assert set(states[(times > 6.01) & (times < 7.99)]) == {GaitState.RAMP_OUT}
    assert set(states[times > 8.01]) == {GaitState.IDLE}
    assert np.abs(points[-1].position).max() == 0.0


def test_pause_freezes_phase_and_shape(robot):
    schedule = GaitSchedule(robot)
    schedule.start(paper_run(cycles=0))
    _, before = run(schedule, 0.0, 2.5)
    schedule.pause()
    _, paused = run(schedule, 2.5, 4.0)
    assert {p.state for p in paused} == {GaitState.PAUSED}
    np.testing.assert_allclose(paused[-1].position, paused[0].position)
    assert np.abs(paused[-1].velocity).max() == 0.0
    schedule.pause(False)
    _, resumed = run(schedule, 4.0, 4.1)
    assert resumed[-1].phase == pytest.approx(
        paused[0].phase + 5 * 2 * math.pi * 0.5 / RATE, abs=1e-9
    )


def test_new_gait_waits_for_the_current_to_ramp_out(robot):
    schedule = GaitSchedule(robot)
    first = schedule.start(paper_run(cycles=0))
    run(schedule, 0.0, 2.5)
    second = schedule.start(paper_run(amplitude=0.5, cycles=1))
    times, points = run(schedule, 2.5, 13.0)
    ids = [p.gait_id for p in points]
    assert ids[0] == first and ids[-1] == ''
    switch = ids.index(second)
    assert times[switch] == pytest.approx(6.0, abs=1.5 / RATE)  # cycle 2 ends, ramp out 4-6 s
    assert np.abs(points[switch].position).max() < 0.02


@pytest.mark.parametrize(
    'spec,reason',
    [
        (paper_run(amplitude=1.5), 'beyond its limits'),
        (paper_run(offset=0.6), 'beyond its limits'),
        (paper_run(frequency=2.0), 'rate limit'),
        (GaitSpec(family='travelling_wave', amplitude=0.3, phase=1.0), None),
        (GaitSpec(family='wiggle'), 'unknown gait family'),
        (GaitSpec(family='harmonic', amplitudes=(0.3,), phases=(0.0,)), '2 amplitudes'),
    ],
)
def test_infeasible_gaits_are_refused_with_a_reason(robot, spec, reason):
    schedule = GaitSchedule(robot)
    if reason is None:
        assert schedule.start(spec)
        return
    with pytest.raises(GaitRefused, match=reason):
        schedule.start(spec)
    assert schedule.step(0.0).state == GaitState.IDLE


def test_five_link_wave_and_a_broken_robot_file(tmp_path):
    robot = load_robot(CONFIG / 'robot_5link.yaml')
    schedule = GaitSchedule(robot)
    schedule.start(
        GaitSpec(
            family='travelling_wave',
            amplitude=0.48,
            phase=-math.pi / 4,
            frequency=0.25,
            ramp_cycles=0,
        )
    )
    point = schedule.step(0.0)
    expected = [0.48 * math.sin(k * -math.pi / 4) for k in range(1, 5)]
    np.testing.assert_allclose(point.position, expected, atol=1e-12)
    bad = tmp_path / 'robot.yaml'
    bad.write_text(
        'robot: {name: r, delta: 1, joints: [],'
        ' links: [{name: a, a: 1, b: 0.5, l: 1}, {name: b, a: 1, b: 0.5, l: 1}]}'
    )
    with pytest.raises(
        ConfigError, match='robot.joints: 0 entries for 2 links; allowed: 1 entries'
    ):
        load_robot(bad)
