"""Gaits: formulas of swimmer_model/doc/model.md, vectorisation, derivatives, ramps."""

import math

import numpy as np
import pytest

from swimmer_model.gaits.families import (
    AmplitudeRamp,
    GaitError,
    HarmonicGait,
    ThreeLinkHarmonic,
    TravellingWave,
    family_parameters,
)


def _central_difference(gait, t, h=1e-6):
    return (gait.theta(t + h) - gait.theta(t - h)) / (2 * h)


def test_three_link_formula():
    gait = ThreeLinkHarmonic(0.8, 1.1, 0.2, omega=2.0)
    t = 0.37
    assert gait.theta(t) == pytest.approx(
        [0.2 + 0.8 * math.cos(2 * t - 0.55), 0.2 + 0.8 * math.cos(2 * t + 0.55)]
    )
    assert (gait.period, gait.n_joints) == (pytest.approx(math.pi), 2)


def test_travelling_wave_formula():
    gait = TravellingWave(4, 0.48, -math.pi / 4, omega=0.5 * math.pi)
    t = 1.3
    expected = [0.48 * math.sin(0.5 * math.pi * t + k * -math.pi / 4) for k in range(1, 5)]
    assert gait.theta(t) == pytest.approx(expected)
    assert gait.period == pytest.approx(4.0)


def test_vectorised_in_time_with_exact_rates():
    gait = HarmonicGait([0.3, 0.5, 0.1], [0.0, 1.0, -2.0], [0.1, 0.0, -0.2], omega=1.7)
    t = np.linspace(-2, 7, 24).reshape(4, 6)
    assert gait.theta(t).shape == gait.theta_dot(t).shape == (4, 6, 3)
    np.testing.assert_allclose(gait.theta_dot(t), _central_difference(gait, t), atol=1e-8)
    np.testing.assert_allclose(gait.theta(t + gait.period), gait.theta(t), atol=1e-12)


def test_family_parameters_match_gait_objects():
    amp, ph, off = family_parameters('harmonic_3link', 2, 0.7, 0.9, 0.1)
    gait = ThreeLinkHarmonic(0.7, 0.9, 0.1)
    np.testing.assert_allclose(HarmonicGait(amp, ph, off).theta(0.4), gait.theta(0.4))
    amp, ph, off = family_parameters('travelling_wave', 4, 0.5, 0.3)
    np.testing.assert_allclose(
        HarmonicGait(amp, ph, off).theta(0.4), TravellingWave(4, 0.5, 0.3).theta(0.4)
    )
    with pytest.raises(GaitError):
        family_parameters('harmonic_3link', 4, 0.5, 0.3)
    with pytest.raises(GaitError):
        family_parameters('spiral', 2, 0.5, 0.3)


@pytest.mark.parametrize(
    'kwargs',
    [
        dict(amplitudes=[1, 2], phases=[0]),
        dict(amplitudes=[1], phases=[math.nan]),
        dict(amplitudes=[1], phases=[0], omega=0.0),
    ],
)
def test_harmonic_rejects_bad_parameters(kwargs):
    with pytest.raises(GaitError):
        HarmonicGait(**kwargs)


def test_ramp_envelope_over_whole_cycles():
    base = ThreeLinkHarmonic(1.0, 1.0, 0.3)
    ramp = AmplitudeRamp(base, ramp_cycles=2, hold_cycles=3)
    period = base.period
    assert ramp.duration == pytest.approx(7 * period)
    np.testing.assert_allclose(
        ramp.envelope(
            [-1.0, 0.0, period, 2 * period, 5 * period, 6 * period, 7 * period, 9 * period]
        ),
        [0, 0, 0.5, 1, 1, 0.5, 0, 0],
        atol=1e-12,
    )
    # full amplitude while holding, the neutral (straight) shape before and after
    t = np.linspace(2 * period, 5 * period, 11)
    np.testing.assert_allclose(ramp.theta(t), base.theta(t))
    np.testing.assert_allclose(ramp.theta(np.array([-0.5, 7 * period + 0.1])), 0.0, atol=1e-12)


def test_ramp_rates_are_exact_and_continuous():
    ramp = AmplitudeRamp(ThreeLinkHarmonic(1.0, 1.0, 0.3), ramp_cycles=1, hold_cycles=1)
    t = np.linspace(0.01, ramp.duration - 0.01, 301)
    np.testing.assert_allclose(ramp.theta_dot(t), _central_difference(ramp, t), atol=1e-7)
    boundaries = np.array([0.0, 1.0, 2.0, 3.0]) * ramp.period
    for side in (-1e-9, 1e-9):  # rates continuous across cycle boundaries
        np.testing.assert_allclose(
            ramp.theta_dot(boundaries + side), ramp.theta_dot(boundaries - side), atol=1e-7
        )


def test_ramp_about_the_mean_shape_keeps_the_offset():
    base = ThreeLinkHarmonic(1.0, 1.0, 0.3)
    ramp = AmplitudeRamp(base, 1, 0, neutral=[0.3, 0.3])
    np.testing.assert_allclose(ramp.theta(0.0), [0.3, 0.3])


def test_open_ended_ramp_and_stop():
    ramp = AmplitudeRamp(TravellingWave(4, 0.5, 0.3), 2)
    assert math.isinf(ramp.duration)
    stopped = ramp.stopped_at(4.5 * ramp.period)
    assert (stopped.hold_cycles, stopped.duration) == (3, pytest.approx(7 * ramp.period))
    early = ramp.stopped_at(0.5 * ramp.period)  # during the ramp in: finish it, then out
    assert early.hold_cycles == 0
    assert isinstance(AmplitudeRamp(stopped.gait, 1, 1), AmplitudeRamp)
    with pytest.raises(GaitError, match='periodic'):
        AmplitudeRamp(stopped, 1, 1)
    with pytest.raises(GaitError):
        AmplitudeRamp(stopped.gait, -1, 1)


def test_cycle_and_phase():
    gait = ThreeLinkHarmonic(1.0, 1.0, omega=2 * math.pi)  # period 1 s
    np.testing.assert_array_equal(gait.cycle([0.0, 0.99, 1.0, 2.5]), [0, 0, 1, 2])
    np.testing.assert_allclose(gait.phase([0.25, 1.75]), [0.25, 0.75])
