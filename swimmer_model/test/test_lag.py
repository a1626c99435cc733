"""Servo lag estimation and lead, against a response with a known delay and gain."""

import math

import numpy as np
import pytest

from swimmer_model.control.lag import LagEstimator, LeadRefused, harmonic_response, lead
from swimmer_model.gaits.modulated import HarmonicCoefficients

OMEGA = 2 * math.pi * 0.5  # [rad/s]


def test_response_recovers_delay_and_gain_of_a_delayed_scaled_signal():
    t = np.arange(0.0, 8.0, 0.01)  # four whole cycles at 100 Hz
    commanded = np.stack([0.1 + 0.78 * np.cos(OMEGA * t - 0.7), 0.78 * np.cos(OMEGA * t + 0.7)], 1)
    lag, gain = np.array([0.05, 0.032]), np.array([0.97, 0.99])
    measured = np.stack(
        [
            0.1 + gain[0] * 0.78 * np.cos(OMEGA * (t - lag[0]) - 0.7),
            gain[1] * 0.78 * np.cos(OMEGA * (t - lag[1]) + 0.7),
        ],
        1,
    )
    measured += np.random.default_rng(3).normal(0.0, 0.002, measured.shape)  # mocap noise
    response = harmonic_response(t, commanded, measured, OMEGA)
    assert response.lag == pytest.approx(lag, abs=1e-3)
    assert response.ratio == pytest.approx(gain, abs=2e-3)
    estimate = LagEstimator().update(response)
    assert estimate.lag == pytest.approx(response.lag)


def test_lead_advances_the_phase_and_refuses_what_the_servos_cannot_follow():
    params = HarmonicCoefficients((0.78, 0.78), (-0.7, 0.7), (0.0, 0.0))
    response = harmonic_response(
        np.arange(0.0, 2.0, 0.01),
        np.cos(OMEGA * np.arange(0.0, 2.0, 0.01))[:, None] * [1, 1],
        0.9 * np.cos(OMEGA * (np.arange(0.0, 2.0, 0.01) - 0.04))[:, None] * [1, 1],
        OMEGA,
    )
    led = lead(params, OMEGA, response, (-1.2, -1.2), (1.2, 1.2), (6.0, 6.0))
    assert led.phases == pytest.approx((-0.7 + OMEGA * 0.04, 0.7 + OMEGA * 0.04), abs=1e-6)
    assert led.amplitudes == pytest.approx((0.78 / 0.9, 0.78 / 0.9), rel=1e-6)
    with pytest.raises(LeadRefused, match='joint 1.*beyond its limits'):
        lead(params, OMEGA, response, (-0.8, -1.2), (0.8, 1.2), (6.0, 6.0))
    with pytest.raises(LeadRefused, match='cannot follow'):
        lead(params, OMEGA, response, (-1.2, -1.2), (1.2, 1.2), (2.0, 6.0))
