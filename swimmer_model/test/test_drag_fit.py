"""Fitting delta, or delta with drag, to runs of a pool whose drag is known."""

import math

import numpy as np
import pytest

from swimmer_model.analysis.cycle_boundaries import STATE_RAMP_IN, STATE_RUNNING, CycleBoundaries
from swimmer_model.analysis.cycles import MeasuredRun, cycles
from swimmer_model.analysis.drag_fit import (
    RunCycles,
    drag_model,
    drag_template,
    fit_model,
    measurement_noise,
    model_against_frequency,
)
from swimmer_model.gaits.families import ThreeLinkHarmonic, three_link_parameters
from swimmer_model.physics import se2
from swimmer_model.physics.drag import LinkResistance
from swimmer_model.physics.dynamics import forced_history
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import net_motion

SWIMMER = Swimmer.prototype_three_link(delta=0.05).immersed((0.003, 0.003, 0.003))
TEMPLATE = LinkResistance.from_geometry(SWIMMER)
RATE = 25.0  # [Hz] samples (exact rates: the Hermite path is accurate at this rate)
NOISE = 2e-4  # [m] per measured coordinate


def pool_run(phi, frequency, truth_delta, truth_scale, rng, cycles=4):
    """A run of the 'pool' (the dynamics at the true delta and drag), its measured cycles
    with noise; the first three cycles (momentum building up) are left out, as a ramp and a
    settling time would be, but integrated by the fit."""
    gait = ThreeLinkHarmonic(0.78, phi, omega=2 * math.pi * frequency)
    t = np.arange(round((cycles + 3) / frequency * RATE) + 1) / RATE
    theta, rate = gait.theta(t), gait.theta_dot(t)
    truth = forced_history(
        SWIMMER.with_delta(truth_delta), TEMPLATE.scaled(1.0, truth_scale), t, theta, theta_dot=rate
    )
    per_cycle = round(RATE / frequency)
    windows = tuple((k * per_cycle, (k + 1) * per_cycle) for k in range(3, cycles + 3))
    measured = np.array(
        [se2.compose(se2.inverse(truth.pose[a]), truth.pose[b])[:2] for a, b in windows]
    )
    return RunCycles(t, theta, rate, windows, measured + rng.normal(0, NOISE, measured.shape))


def test_delta_and_drag_are_recovered_and_only_the_drag_model_explains_the_data():
    rng = np.random.default_rng(11)
    runs = [pool_run(phi, f, 0.1, 0.6, rng) for phi, f in ((0.6, 0.25), (1.5, 0.25), (1.0, 0.5))]
    assert measurement_noise(runs) == pytest.approx(NOISE, rel=0.5)
    drag = fit_model(SWIMMER, runs, TEMPLATE, free=('delta', 'quadratic'))
    assert abs(drag.values['delta'] - 0.1) < 3 * drag.stderr['delta'] + 0.01
    assert abs(drag.values['quadratic'] - 0.6) < 3 * drag.stderr['quadratic'] + 0.03
    assert 0 < drag.stderr['delta'] < 0.1 and drag.explains
    perfect = fit_model(SWIMMER, runs, None, free=('delta',))
    assert not perfect.explains and perfect.rms_residual > 5 * drag.rms_residual
    assert 'does not explain' in perfect.line() and 'explains the data' in drag.line()


def test_bad_requests_are_refused():
    rng = np.random.default_rng(1)
    runs = [pool_run(1.0, 0.5, 0.05, 1.0, rng, cycles=1)]
    with pytest.raises(ValueError, match='free parameters'):
        fit_model(SWIMMER, runs, TEMPLATE, free=('viscosity',))
    with pytest.raises(ValueError, match='template'):
        fit_model(SWIMMER, runs, None, free=('delta', 'linear'))


def test_the_frequency_curves_are_flat_for_the_perfect_fluid_and_rise_with_drag():
    amplitudes, phases, offsets = three_link_parameters(0.78, 1.0)
    curves = model_against_frequency(
        SWIMMER,
        amplitudes,
        phases,
        offsets,
        [0.1, 0.25, 0.5, 1.0],
        0.05,
        {'delta': 0.1, 'quadratic': 1.0, 'linear': 1.0},
        TEMPLATE,
    )
    assert np.ptp(curves.perfect[:, 0]) == 0.0
    expected = net_motion(SWIMMER, ThreeLinkHarmonic(0.78, 1.0)).X
    assert curves.perfect[0, 0] == pytest.approx(expected, rel=1e-9)
    x = curves.drag[:, 0]
    assert np.all(np.diff(x) > 0) and x[-1] > 1.5 * x[0]  # viscous drag weighs most slowly


def test_the_drag_model_predicts_a_pools_cycles_through_the_analysis_cycles():
    """analysis.cycles' usable cycles of a run of the pool (its truth as the mocap), the
    drag model at the pool's values reproduces their measured motion; at delta alone not."""
    frequency, total = 0.5, 6
    gait = ThreeLinkHarmonic(0.78, 1.0, omega=2 * math.pi * frequency)
    t = np.arange(0.0, (total + 0.3) / frequency, 0.01) + 0.0037
    theta, rate = gait.theta(t), gait.theta_dot(t)
    immersed, template = drag_template(SWIMMER.with_delta(0.1))
    truth = forced_history(immersed, template.scaled(1.0, 0.6), t, theta, theta_dot=rate)
    run = MeasuredRun(t, truth.pose, theta, rate, np.ones(t.size, bool))
    boundaries = CycleBoundaries()
    for stamp in np.arange(0.0, (total + 0.3) / frequency, 0.02):
        s = 2 * math.pi * frequency * stamp
        cycle = min(int(s // (2 * math.pi)), total - 1)
        state = STATE_RAMP_IN if cycle == 0 else STATE_RUNNING
        boundaries.add(stamp, s % (2 * math.pi), cycle, 'g-1', state)
    usable = [c for c in cycles(run, boundaries) if c.usable]
    assert len(usable) >= 3
    measured = np.array([c.measured for c in usable])
    model = drag_model(SWIMMER, [(run, usable)])
    at_truth = model.predict(np.array([0.1, 0.6, 1.0]))
    np.testing.assert_allclose(at_truth[:, :2], measured[:, :2], atol=2e-4)
    without = model.predict(np.array([0.1, 0.0, 0.0]))
    assert np.abs(without[:, 0] - measured[:, 0]).min() > 5e-3
