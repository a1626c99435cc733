"""The model core at the stop (live_prediction.stop), its sample checks and its outlines.

The stop runs on a fake clock whose sleep moves it on: deterministic, no DDS, no sleeps.
The gait is tests/test_model_stop.py's: a 0.5 Hz gait's setpoints (50 Hz) and states
(100 Hz) up to just before a cycle boundary, states past it; the expected cycle of each state
is the gait's own (phase 2 pi f t).
"""

import math

import numpy as np
import pytest

from swimmer_model.analysis.live_prediction import (
    SOURCE_POLL,
    SOURCE_WAIT,
    LivePrediction,
    MeasuredState,
    measured_state,
    processing_summary,
    stop,
)
from swimmer_model.analysis.outlines import MEASURED_RGBA, PREDICTED_RGBA, outlines
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import link_poses

SWIMMER = Swimmer.prototype_three_link(delta=0.05)
FREQUENCY = 0.5  # [Hz]: a cycle boundary every 2 s
SETPOINT_PERIOD, STATE_PERIOD = 0.02, 0.01  # [s]
BOUNDARY = 2.0  # [s]: where cycle 1 ends and cycle 2 begins
GAIT = ThreeLinkHarmonic(0.78, 1.2, omega=2 * math.pi * FREQUENCY)
TIMES = [0.005 + STATE_PERIOD * j for j in range(205)]  # to 2.045 s, clear of the boundary
LAST_SETPOINT = BOUNDARY - SETPOINT_PERIOD  # the last one of cycle 1


class FakeClock:
    """A clock that only its sleep moves."""

    def __init__(self) -> None:
        self.now = 100.0
        self.slept = 0

    def __call__(self) -> float:
        return self.now

    def sleep(self, seconds: float) -> None:
        self.now += seconds
        self.slept += 1


def cycle_of(t: float) -> int:
    """The gait's cycle counter at t [s] after its start: 1 in the first cycle."""
    return 1 + math.floor(FREQUENCY * t)


def add_setpoint(core: LivePrediction, t: float) -> list:
    phase = (2 * math.pi * FREQUENCY * t) % (2 * math.pi)
    return core.add_setpoint(t, phase, cycle_of(t), 'stop-1', 2, None, FREQUENCY)


def state(t: float) -> MeasuredState:
    return MeasuredState(
        t, np.array([2.0, 0.75, 0.0]), GAIT.theta(t), GAIT.theta_dot(t), True, key=t
    )


def fed_up_to_the_boundary() -> tuple[LivePrediction, dict[float, int]]:
    """A core with cycle 1's setpoints and every state; the cycles it has labelled."""
    core, labelled = LivePrediction(SWIMMER), {}
    for k in range(round(LAST_SETPOINT / SETPOINT_PERIOD) + 1):
        record(labelled, add_setpoint(core, k * SETPOINT_PERIOD))
    for t in TIMES:
        record(labelled, core.add_state(state(t)))
    return core, labelled


def record(labelled: dict[float, int], results: list) -> None:
    for prediction, _ in results:
        if prediction is not None:
            labelled[round(prediction.key, 3)] = prediction.cycle


def test_states_waiting_at_the_stop_take_the_cycle_of_the_setpoint_sent_meanwhile():
    core, labelled = fed_up_to_the_boundary()
    covered = sum(t <= LAST_SETPOINT for t in TIMES)
    assert len(labelled) == covered  # the states after the last setpoint wait for the next
    clock, takes = FakeClock(), []

    def take() -> None:  # the gait generator's last setpoint comes at the second take
        takes.append(clock())
        if len(takes) == 2:
            record(labelled, add_setpoint(core, TIMES[-1] - STATE_PERIOD / 2))

    record(labelled, stop(core, take, lambda: len(takes) < 3, clock, clock.sleep))
    assert sorted(labelled) == [round(t, 3) for t in TIMES]
    assert {t: labelled[round(t, 3)] for t in TIMES} == {t: cycle_of(t) for t in TIMES}
    assert sum(cycle_of(t) == 2 for t in TIMES) == 5  # the states past the boundary
    # 2.045 s waits on (no setpoint after it) until the publisher has left: the look after
    # the third take
    assert clock.slept == 2 and len(takes) == 4 and core.waiting is None


def test_without_a_setpoint_publisher_the_waiting_states_are_flushed_at_once():
    core, labelled = fed_up_to_the_boundary()
    clock, takes = FakeClock(), []
    record(labelled, stop(core, lambda: takes.append(1), lambda: False, clock, clock.sleep))
    assert clock.slept == 0 and len(takes) == 2  # the take before the look and after it
    assert sorted(labelled) == [round(t, 3) for t in TIMES]
    assert {labelled[round(t, 3)] for t in TIMES if t > BOUNDARY} == {1}  # the last cycle known


def test_the_wait_ends_at_its_deadline_when_no_setpoint_comes():
    core, labelled = fed_up_to_the_boundary()
    clock = FakeClock()
    start = clock()
    record(labelled, stop(core, lambda: None, lambda: True, clock, clock.sleep))
    assert SOURCE_WAIT < clock() - start <= SOURCE_WAIT + 2 * SOURCE_POLL
    assert clock.slept == pytest.approx(SOURCE_WAIT / SOURCE_POLL, abs=2)
    assert sorted(labelled) == [round(t, 3) for t in TIMES] and core.waiting is None


def test_the_wait_ends_when_the_states_known_at_the_stop_are_through():
    """States newer than those known at the stop do not hold it up."""
    core, labelled = fed_up_to_the_boundary()
    clock, takes = FakeClock(), []

    def take() -> None:  # a setpoint that lets the known states through, and a newer state
        takes.append(1)
        if len(takes) == 2:
            record(labelled, add_setpoint(core, TIMES[-1] + STATE_PERIOD / 2))
            record(labelled, core.add_state(state(TIMES[-1] + 1.0)))

    record(labelled, stop(core, take, lambda: True, clock, clock.sleep))
    assert clock.slept == 1 and len(takes) == 3
    assert len(labelled) == len(TIMES) + 1


def test_nothing_waiting_is_one_take_and_the_flush():
    core, clock, takes = LivePrediction(SWIMMER), FakeClock(), []
    assert stop(core, lambda: takes.append(1), lambda: True, clock, clock.sleep) == []
    assert takes == [1] and clock.slept == 0


def test_a_sample_is_valid_only_when_flagged_and_every_number_is_finite():
    pose, theta, rates = np.zeros(3), np.zeros(2), np.zeros(2)
    assert measured_state(1.0, pose, theta, rates, True, 'k').valid
    assert measured_state(1.0, pose, theta, rates, True, 'k').key == 'k'
    assert not measured_state(1.0, pose, theta, rates, False).valid
    for bad in (np.array([0.0, math.nan, 0.0]), np.array([math.inf, 0.0])):
        args = [pose, theta, rates]
        args[0 if bad.size == 3 else 1] = bad
        assert not measured_state(1.0, *args, True).valid
    assert not measured_state(1.0, pose, theta, np.array([0.0, math.nan]), True).valid


def test_a_state_of_another_robot_is_refused_with_its_reason():
    core = LivePrediction(SWIMMER)
    assert core.refusal(2, 2) is None
    assert core.refusal(4, 4) == 'state with 4 joint angles, the robot has 2: ignored'
    assert core.refusal(2, 3) is not None


def test_outlines_are_the_links_on_the_measured_and_the_valid_predicted_pose():
    core, theta = LivePrediction(SWIMMER), np.array([0.3, -0.5])
    add_setpoint(core, 0.0)
    (prediction, _), *_ = core.add_state(
        MeasuredState(0.0, np.array([1.0, 2.0, 0.4]), theta, theta, True)
    )
    prediction = type(prediction)(**{**vars(prediction), 'predicted': np.array([1.5, 2.0, 1.0])})
    shown = outlines(SWIMMER, prediction, theta)
    assert [(e.ns, e.index) for e in shown] == [
        (ns, k) for ns in ('measured', 'predicted') for k in range(3)
    ]
    local = link_poses(SWIMMER, theta)
    for ns, base, rgba in (
        ('measured', prediction.measured, MEASURED_RGBA),
        ('predicted', prediction.predicted, PREDICTED_RGBA),
    ):
        expected = se2.compose(base, local)
        got = [e for e in shown if e.ns == ns]
        np.testing.assert_allclose([(e.x, e.y, e.yaw) for e in got], expected)
        assert [(e.a, e.b) for e in got] == [(link.a, link.b) for link in SWIMMER.links]
        assert {e.rgba for e in got} == {rgba}
    held = type(prediction)(**{**vars(prediction), 'predicted_valid': False})
    assert {e.ns for e in outlines(SWIMMER, held, theta)} == {'measured'}


def test_the_processing_report_gives_the_count_and_percentiles_in_ms():
    assert processing_summary([0.001] * 99 + [0.002]) == (
        '100 states, processing p50 1.000 ms, p99 1.010 ms'
    )
