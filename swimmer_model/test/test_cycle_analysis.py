"""Usable cycles, gaps and the fit, offline (analysis.cycles) and live (live_prediction).

The swimmer's truth is the model at the pool's delta, sampled at 100 Hz like the mocap; the
per-cycle reference is the spectral net motion of the gait (an independent integration).
"""

import math

import numpy as np
import pytest

from swimmer_model.analysis import cycles as cyc
from swimmer_model.analysis.cycle_boundaries import (
    STATE_IDLE,
    STATE_RAMP_IN,
    STATE_RAMP_OUT,
    STATE_RUNNING,
    CycleBoundaries,
)
from swimmer_model.analysis.fit import CycleModel, Parameter, cycle_noise, fit, perfect_fluid
from swimmer_model.analysis.live_prediction import LivePrediction, MeasuredState
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import net_motion, predict_history

FREQUENCY = 0.5  # Hz
RATE = 100.0  # Hz, the mocap rate
TICK = 0.02  # s, the generator's setpoint period
CYCLES = 6  # ramp in, 4 at full amplitude, ramp out
POOL = Swimmer.prototype_three_link(delta=0.05)
GAIT = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * FREQUENCY)
REFERENCE = net_motion(POOL, GAIT)  # per cycle


def state_of(cycle: int) -> int:
    return STATE_RAMP_IN if cycle == 0 else STATE_RAMP_OUT if cycle == CYCLES - 1 else STATE_RUNNING


def setpoints(t_end: float, start: float = 0.0, gait_id: str = 'g-1', frequency=FREQUENCY):
    """(stamp, phase, cycle, gait id, state) of the generator's ticks; idle after the gait."""
    out = []
    for t in np.arange(0.0, t_end, TICK):
        s = 2 * math.pi * frequency * (t - start)
        cycle = int(s // (2 * math.pi))
        if t < start or cycle >= CYCLES:
            out.append((t, 0.0, max(min(cycle, CYCLES - 1), 0), '', STATE_IDLE))
        else:
            out.append((t, s % (2 * math.pi), cycle, gait_id, state_of(cycle)))
    return out


def measured(offset: float = 0.0037):
    """The swimmer sampled at 100 Hz, mocap stamps not aligned with the ticks."""
    t = np.arange(0.0, (CYCLES + 0.3) / FREQUENCY, 1 / RATE) + offset
    truth = predict_history(POOL, t, GAIT.theta(t), GAIT.theta_dot(t), pose0=(2.0, 0.7, 0.4))
    return cyc.MeasuredRun(t, truth.pose, GAIT.theta(t), GAIT.theta_dot(t), np.ones(t.size, bool))


def damaged(run: cyc.MeasuredRun, invalid=(), lost=()) -> cyc.MeasuredRun:
    """The run with samples marked invalid (garbage in them) and others never received."""
    valid = run.valid.copy()
    theta, pose = run.theta.copy(), run.pose.copy()
    for lo, hi in invalid:
        valid[lo:hi] = False
        theta[lo:hi] = 9.0
        pose[lo:hi] = -5.0
    keep = np.ones(run.t.size, bool)
    for lo, hi in lost:
        keep[lo:hi] = False
    return cyc.MeasuredRun(run.t[keep], pose[keep], theta[keep], run.theta_dot[keep], valid[keep])


def boundaries_of(points) -> CycleBoundaries:
    b = CycleBoundaries()
    for p in points:
        b.add(*p)
    return b


def index_at(run: cyc.MeasuredRun, t: float) -> int:
    return int(np.searchsorted(run.t, t))


def live(run: cyc.MeasuredRun, points):
    """Feed a LivePrediction in time order, as the node would; all its results."""
    core = LivePrediction(POOL)
    results, k = [], 0
    for i in range(run.t.size):
        while k < len(points) and points[k][0] <= run.t[i]:
            results += core.add_setpoint(*points[k])
            k += 1
        results += core.add_state(
            MeasuredState(
                run.t[i], run.pose[i], run.theta[i], run.theta_dot[i], bool(run.valid[i]), i
            )
        )
    results += core.flush()
    return [p for p, _ in results if p is not None], [c for _, c in results if c is not None]


# ---- which cycles are usable --------------------------------------------------------------
def test_ramps_are_cut_and_shown_but_not_usable_and_the_rest_match_the_reference():
    run = measured()
    found = cyc.cycles(run, boundaries_of(setpoints(run.t[-1])))
    assert [c.index for c in found] == list(range(CYCLES))  # idle time is no cycle
    assert [c.quality.excluded for c in found] == ['ramp in'] + [''] * 4 + ['ramp out']
    for c in found[1:-1]:
        assert c.start == pytest.approx(c.index / FREQUENCY, abs=1e-9)  # from the phase
        assert c.quality.expected == c.quality.received == 200
        assert c.quality.longest_gap == pytest.approx(1 / RATE)
        assert c.measured[0] == pytest.approx(REFERENCE.X, rel=1e-6)
        assert c.measured[1] == pytest.approx(REFERENCE.Y, abs=1e-6 * abs(REFERENCE.X))
        predicted = cyc.predicted_nets(POOL, [c.path])[0]
        np.testing.assert_allclose(predicted[:2], c.measured[:2], rtol=0, atol=1e-8)


def test_cycles_next_to_a_gait_change_or_a_frequency_change_are_excluded():
    b, s = CycleBoundaries(), 0.0
    for t in np.arange(0.0, 16.0, TICK):  # gait a for 8 s, then b; b from 12.5 s on at 1 Hz
        gait_id, f = ('a-1', 0.5) if t < 8.0 else ('b-2', 0.5 if t <= 12.5 + 1e-9 else 1.0)
        if t == pytest.approx(8.0):
            s = 0.0  # a new gait starts at phase 0
        elif t > 0:
            s += 2 * math.pi * f * TICK
        b.add(t, s % (2 * math.pi), int(s // (2 * math.pi) + 1e-9), gait_id, STATE_RUNNING)
    assert [c.key for c in b.cycles][3:7] == [(3, 'a-1'), (0, 'b-2'), (1, 'b-2'), (2, 'b-2')]
    reasons = [b.exclusion(i) for i in range(len(b.cycles) - 1)]
    assert reasons == [
        'first recorded cycle',
        '',
        '',
        'before a gait change',
        'after a gait change',
        '',
        'frequency change',
        'after a frequency change',
        '',
    ]


# ---- gaps ---------------------------------------------------------------------------------
def test_gaps_and_invalid_boundary_samples_give_the_clean_numbers_or_the_right_reason():
    run = measured()
    points = setpoints(run.t[-1])
    clean = {c.index: c for c in cyc.cycles(run, boundaries_of(points))}
    b1, b3 = index_at(run, 1 / FREQUENCY), index_at(run, 3 / FREQUENCY)
    hurt = damaged(
        run,
        invalid=[
            (b1 - 2, b1 + 3),  # 5 invalid samples around the start of cycle 1
            (b1 + 100, b1 + 118),  # 0.18 s mid cycle 1
            (b3 + 60, b3 + 100),  # 0.40 s in cycle 3: too long to bridge
        ],
        lost=[(b1 + 150, b1 + 157)],  # 7 frames never received in cycle 1
    )
    found = {c.index: c for c in cyc.cycles(hurt, boundaries_of(points))}
    one = found[1]
    assert one.usable
    assert one.quality.received == 193 and one.quality.lost == 7
    assert one.quality.invalid == 3 + 18  # after the boundary, and mid cycle
    assert one.quality.longest_gap == pytest.approx(0.19, abs=1e-9)
    # The same numbers to 0.1 % of a cycle's advance (the boundary pose interpolated across
    # 60 ms of invalid samples: 0.4 um), where the old cut read a cycle 70 % long.
    for index in (1, 2, 4):
        a, b = found[index], clean[index]
        assert a.usable and a.start == b.start
        pa, pb = cyc.predicted_nets(POOL, [a.path])[0], cyc.predicted_nets(POOL, [b.path])[0]
        for x, y in ((a.measured, b.measured), (pa, pb)):
            np.testing.assert_allclose(x[:2], y[:2], rtol=0, atol=1e-3 * abs(REFERENCE.X))
            assert x[2] == pytest.approx(y[2], abs=1e-5)  # [rad]
    assert found[3].path is None and not found[3].usable
    assert found[3].quality.excluded == 'mocap gap 0.410 s > 0.25 s'


def test_a_boundary_inside_a_long_gap_has_no_measured_motion():
    run = measured()
    b2 = index_at(run, 2 / FREQUENCY)
    hurt = damaged(run, invalid=[(b2 - 20, b2 + 20)])
    found = {c.index: c for c in cyc.cycles(hurt, boundaries_of(setpoints(run.t[-1])))}
    for index in (1, 2):
        assert not found[index].usable and np.all(np.isnan(found[index].measured))
        assert found[index].quality.excluded.startswith('mocap gap 0.4')


# ---- live: the model node's core ----------------------------------------------------------
def test_live_summaries_equal_the_offline_cycles_and_every_state_gets_a_prediction():
    run = measured()
    b1, b3 = index_at(run, 1 / FREQUENCY), index_at(run, 3 / FREQUENCY)
    hurt = damaged(
        run,
        invalid=[(0, 5), (b1 - 2, b1 + 3), (b1 + 100, b1 + 118), (b3 + 60, b3 + 100)],
        lost=[(b1 + 150, b1 + 157)],
    )
    points = setpoints(hurt.t[-1])
    predictions, summaries = live(hurt, points)
    assert [p.key for p in predictions] == list(range(hurt.t.size))
    assert not any(p.predicted_valid for p in predictions[:5])  # before the first valid
    offline = cyc.cycles(hurt, boundaries_of(points))
    assert [s.cycle.index for s in summaries] == [c.index for c in offline]
    for s, c in zip(summaries, offline, strict=True):
        assert s.cycle.quality == c.quality
        np.testing.assert_allclose(s.cycle.measured, c.measured, rtol=0, atol=1e-12)
        expected = cyc.predicted_nets(POOL, [c.path])[0] if c.path else np.full(3, np.nan)
        np.testing.assert_allclose(s.predicted, expected, rtol=0, atol=1e-12)


def test_live_bridges_a_short_gap_along_the_joint_angles_on_both_sides():
    run = measured()
    b1 = index_at(run, 1 / FREQUENCY)
    hurt = damaged(run, invalid=[(b1 + 100, b1 + 120)])  # 0.2 s, garbage inside
    predictions, _ = live(hurt, setpoints(hurt.t[-1]))
    clean, _ = live(run, setpoints(run.t[-1]))
    after = b1 + 120
    assert predictions[after].predicted_valid
    # Bridged: the prediction after the gap is where the clean one is (to 0.1 % of a cycle's
    # advance), not where end-rate extrapolation would put it.
    error = np.hypot(*(predictions[after].predicted - clean[after].predicted)[:2])
    assert error < 1e-3 * abs(REFERENCE.X)
    np.testing.assert_array_equal(predictions[after - 5].predicted, predictions[b1 + 99].predicted)


def test_a_long_gap_ends_the_cycle_prediction_and_re_anchors_the_open_loop_visibly():
    run = measured()
    b2 = index_at(run, 2 / FREQUENCY)
    hurt = damaged(run, invalid=[(b2 + 50, b2 + 90)])  # 0.4 s
    predictions, summaries = live(hurt, setpoints(hurt.t[-1]))
    back = predictions[b2 + 90]
    assert not back.predicted_valid and np.all(np.isnan(back.predicted))
    assert back.open_loop_anchor == pytest.approx(hurt.t[b2 + 90])
    np.testing.assert_allclose(back.open_loop, back.measured, atol=1e-12)
    assert predictions[b2 + 40].open_loop_anchor == pytest.approx(hurt.t[0])
    next_cycle = predictions[index_at(hurt, 3 / FREQUENCY) + 1]
    assert next_cycle.predicted_valid  # re-anchored at the next cycle start, as always
    two = next(s for s in summaries if s.cycle.index == 2)
    assert not two.cycle.usable and np.all(np.isnan(two.predicted))


def test_states_wait_for_their_setpoints_so_callback_order_does_not_matter():
    run = measured()
    points = setpoints(run.t[-1])

    def feed(states_first: bool):
        core, out, k = LivePrediction(POOL), [], 0
        for i in range(run.t.size):
            sample = MeasuredState(run.t[i], run.pose[i], run.theta[i], run.theta_dot[i], True, i)
            due = []
            while k < len(points) and points[k][0] <= run.t[i]:
                due.append(points[k])
                k += 1
            feeds = [lambda s=sample: core.add_state(s)] + [
                lambda p=p: core.add_setpoint(*p) for p in due
            ]
            for f in feeds if states_first else feeds[::-1]:
                out += f()
        return out + core.flush()

    early, late = feed(states_first=False), feed(states_first=True)
    keys = [p.key for p, _ in late if p is not None]
    assert [p.key for p, _ in early if p is not None] == keys == list(range(run.t.size))
    for (p1, c1), (p2, c2) in zip(early, late, strict=True):
        if p1 is not None:
            np.testing.assert_array_equal(p1.predicted, p2.predicted)
        assert (c1 is None) == (c2 is None)


def test_a_repeated_stamp_still_gets_a_prediction_and_is_not_integrated():
    core = LivePrediction(POOL)
    theta = np.array([0.1, -0.1])
    core.update(MeasuredState(0.0, np.zeros(3), theta, np.zeros(2), True))
    [(first, _)] = core.update(MeasuredState(0.01, np.zeros(3), theta + 0.01, np.ones(2), True))
    [(again, _)] = core.update(MeasuredState(0.01, np.zeros(3), theta + 0.05, np.ones(2), True))
    np.testing.assert_array_equal(first.predicted, again.predicted)


# ---- fits ---------------------------------------------------------------------------------
def usable_cycles(run: cyc.MeasuredRun):
    return [c for c in cyc.cycles(run, boundaries_of(setpoints(run.t[-1]))) if c.usable]


def test_the_fit_recovers_delta_with_an_error_that_covers_the_truth_under_noise():
    run = measured()
    rng = np.random.default_rng(3)
    noisy = cyc.MeasuredRun(
        run.t,
        run.pose + np.c_[rng.normal(0, 2e-5, (run.t.size, 2)), np.zeros(run.t.size)],
        run.theta,
        run.theta_dot,
        run.valid,
    )
    found = usable_cycles(noisy)
    noise = cycle_noise(noisy)
    assert noise == pytest.approx(math.sqrt(2) * 2e-5, rel=0.15)
    result = fit(perfect_fluid(POOL, [c.path for c in found]), [c.measured for c in found], noise)
    delta = result['delta']
    assert abs(delta.value - 0.05) < 4 * delta.stderr and 0 < delta.stderr < 0.01
    assert not delta.at_bound and result.warnings == ()


def test_a_fit_at_its_bound_is_flagged():
    found = usable_cycles(measured())
    # Motion 30 % beyond what even full added mass predicts: the data want delta > 1.
    full = cyc.predicted_nets(POOL.with_delta(1.0), [c.path for c in found])
    result = fit(perfect_fluid(POOL, [c.path for c in found]), 1.3 * full, 1e-6)
    delta = result['delta']
    assert delta.at_bound and delta.value == pytest.approx(1.0)
    assert any('sits at its bound 1' in w for w in result.warnings)


def test_a_model_that_does_not_explain_the_data_is_flagged():
    found = usable_cycles(measured())
    paths = [c.path for c in found]
    measured_nets = np.array([c.measured for c in found])
    measured_nets[::2, 1] += 2e-4  # a sideways drift every other cycle, 0.2 mm
    result = fit(perfect_fluid(POOL, paths), measured_nets, 1e-6)
    assert any('does not explain the data' in w for w in result.warnings)
    # Another fitted parameter is one more Parameter: here a sideways drift per cycle.
    drift = np.array([0.0, 1.0, 0.0])
    model = CycleModel(
        (Parameter('delta', (1e-3, 1.0), 0.1), Parameter('drift', (-1e-2, 1e-2), 0.0)),
        lambda v: cyc.predicted_nets(POOL.with_delta(float(v[0])), paths) + v[1] * drift,
    )
    two = fit(model, np.array([c.measured for c in found]) + 1e-4 * drift, 1e-6)
    assert two['delta'].value == pytest.approx(0.05, rel=1e-4)
    assert two['drift'].value == pytest.approx(1e-4, rel=1e-3)
    assert two.warnings == ()
