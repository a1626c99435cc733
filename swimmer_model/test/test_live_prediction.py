"""The model node's core against the library: cycle summaries, re-anchoring, invalid frames."""

import math

import numpy as np
import pytest

from swimmer_model.analysis.live_prediction import MAX_GAP, LivePrediction, Sample
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import net_motion, predict_history

FREQUENCY = 0.5  # Hz
RATE = 100.0  # Hz, the mocap rate


def measured_run(swimmer, gait, cycles, start=(1.0, 0.5, 0.3)):
    t = np.arange(0.0, cycles / FREQUENCY + 1e-9, 1.0 / RATE)
    truth = predict_history(swimmer, t, gait.theta(t), gait.theta_dot(t), pose0=start)
    return t, truth.pose, gait.theta(t), gait.theta_dot(t)


def phase_at(t: float) -> float:
    return (2 * math.pi * FREQUENCY * t) % (2 * math.pi)


def feed(core, t, poses, theta, theta_dot, valid=None):
    predictions, cycles = [], []
    for i in range(t.size):
        core.boundaries.add(t[i], phase_at(t[i]), int(t[i] * FREQUENCY + 1e-9), 'g-1')
        ok = True if valid is None else bool(valid[i])
        p, c = core.update(Sample(t[i], poses[i], theta[i], theta_dot[i], ok))
        predictions.append(p)
        if c is not None:
            cycles.append(c)
    return predictions, cycles


def test_cycle_summaries_match_the_net_motion_when_the_model_is_the_truth():
    swimmer = Swimmer.prototype_three_link(delta=0.05)
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY)
    t, poses, theta, theta_dot = measured_run(swimmer, gait, 4)
    _, cycles = feed(LivePrediction(swimmer), t, poses, theta, theta_dot)
    assert [c.cycle for c in cycles] == [0, 1, 2, 3]  # the last sample starts cycle 4
    expected = net_motion(swimmer, gait)
    for c in cycles:
        np.testing.assert_allclose(c.predicted, c.measured, atol=1e-9)
        assert c.measured[0] == pytest.approx(expected.X, rel=1e-3)
        assert c.samples == int(RATE / FREQUENCY) and c.invalid_samples == 0


def test_a_different_delta_overestimates_and_open_loop_drifts_while_cycles_reanchor():
    pool = Swimmer.prototype_three_link(delta=0.05)
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY)
    t, poses, theta, theta_dot = measured_run(pool, gait, 4)
    predictions, cycles = feed(LivePrediction(pool.with_delta(1.0)), t, poses, theta, theta_dot)
    ratio = np.mean([c.predicted[0] / c.measured[0] for c in cycles])
    assert ratio > 1.2  # the paper: full added mass overestimates the floating swimmer
    last = predictions[-1]
    cycle_error = np.hypot(*last.error[:2])
    open_loop_error = np.hypot(*(last.open_loop - last.measured)[:2])
    assert open_loop_error > 2 * cycle_error


def test_invalid_frames_are_flagged_and_not_integrated_through():
    swimmer = Swimmer.prototype_three_link(delta=0.05)
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY)
    t, poses, theta, theta_dot = measured_run(swimmer, gait, 3)
    valid = np.ones(t.size, bool)
    valid[250:260] = False  # a short occlusion: 0.1 s
    garbage = theta.copy()
    garbage[250:260] = 9.0  # what an invalid frame might carry
    predictions, cycles = feed(LivePrediction(swimmer), t, poses, garbage, theta_dot, valid)
    assert [p.valid for p in predictions[248:262]] == [True] * 2 + [False] * 10 + [True] * 2
    held = predictions[251].predicted
    np.testing.assert_array_equal(predictions[259].predicted, held)
    assert cycles[1].invalid_samples == 10
    # Hermite across 0.1 s of a 2 s cycle: the cycle's prediction stays close to the truth.
    np.testing.assert_allclose(cycles[1].predicted[:2], cycles[1].measured[:2], atol=2e-4)


def test_long_gap_reanchors_at_the_measured_pose():
    swimmer = Swimmer.prototype_three_link(delta=0.05)
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY)
    t, poses, theta, theta_dot = measured_run(swimmer, gait, 2)
    valid = np.ones(t.size, bool)
    gap = int(2 * MAX_GAP * RATE)
    valid[20 : 20 + gap] = False
    predictions, _ = feed(LivePrediction(swimmer), t, poses, theta, theta_dot, valid)
    back = predictions[20 + gap]
    np.testing.assert_allclose(back.predicted, back.measured, atol=1e-12)


def test_nothing_before_the_first_valid_sample():
    swimmer = Swimmer.prototype_three_link()
    core = LivePrediction(swimmer)
    p, c = core.update(Sample(0.0, np.zeros(3), np.zeros(2), np.zeros(2), False))
    assert p is None and c is None


def test_a_repeated_stamp_is_skipped_not_fatal():
    swimmer = Swimmer.prototype_three_link(delta=0.05)
    core = LivePrediction(swimmer)
    theta = np.array([0.1, -0.1])
    core.update(Sample(0.0, np.zeros(3), theta, np.zeros(2), True))
    first, _ = core.update(Sample(0.01, np.zeros(3), theta + 0.01, np.ones(2), True))
    again, _ = core.update(Sample(0.01, np.zeros(3), theta + 0.02, np.ones(2), True))
    later, _ = core.update(Sample(0.02, np.zeros(3), theta + 0.02, np.ones(2), True))
    assert first is not None and again is None and later is not None


def test_states_wait_for_their_setpoints_so_callback_order_does_not_matter():
    swimmer = Swimmer.prototype_three_link(delta=0.05)
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY)
    t, poses, theta, theta_dot = measured_run(swimmer, gait, 3)
    samples = [Sample(t[i], poses[i], theta[i], theta_dot[i], True, key=i) for i in range(t.size)]
    setpoints = [
        (t[i], phase_at(t[i]), int(t[i] * FREQUENCY + 1e-9), 'g-1') for i in range(0, t.size, 2)
    ]

    def run(states_first: bool):
        core, out = LivePrediction(swimmer), []
        for i, sample in enumerate(samples):
            feeds = [lambda s=sample: core.add_state(s)]
            if i % 2 == 0:
                feeds.append(lambda k=i // 2: core.add_setpoint(*setpoints[k]))
            for feed in feeds if states_first else feeds[::-1]:
                out += feed()
        return out

    early, late = run(states_first=False), run(states_first=True)
    assert [p.key for p, _ in early] == [p.key for p, _ in late] == list(range(t.size))
    for (p1, c1), (p2, c2) in zip(early, late, strict=True):
        np.testing.assert_array_equal(p1.predicted, p2.predicted)
        assert (c1 is None) == (c2 is None)
    assert sum(c is not None for _, c in late) == 3  # the last sample opens cycle 3


def test_no_summary_for_the_time_before_the_gait():
    swimmer = Swimmer.prototype_three_link(delta=0.05)
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY)
    t, poses, theta, theta_dot = measured_run(swimmer, gait, 2)
    core, summaries = LivePrediction(swimmer), []
    for i in range(t.size):
        # Idle setpoints (no gait id) for the first second, then the gait's.
        gait_id = 'g-1' if t[i] >= 1.0 else ''
        cycle = int((t[i] - 1.0) * FREQUENCY) if gait_id else 0
        phase = (2 * math.pi * FREQUENCY * (t[i] - 1.0)) % (2 * math.pi) if gait_id else 0.0
        for _, summary in core.add_setpoint(t[i], phase, cycle, gait_id) + core.add_state(
            Sample(t[i], poses[i], theta[i], theta_dot[i], True)
        ):
            if summary is not None:
                summaries.append(summary)
    assert [s.gait_id for s in summaries] == ['g-1']  # cycle 0 of the gait, closed at 3 s
