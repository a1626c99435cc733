"""Prediction from sampled joint-angle histories (mocap) and the online PoseIntegrator."""

import math

import numpy as np
import pytest

from swimmer_model.gaits.families import ThreeLinkHarmonic, TravellingWave
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.simulate import (
    HistoryError,
    PoseIntegrator,
    net_motion,
    predict_history,
    trajectory,
)

SWIMMER = Swimmer.prototype_three_link()
GAIT = ThreeLinkHarmonic(0.78, 1.2, 0.2, omega=2 * math.pi * 0.5)  # a turning prototype gait


def _exact_net(swimmer, gait):
    motion = net_motion(swimmer, gait)
    return np.array([motion.X, motion.Y, motion.dbeta])


def _samples(gait, count, periods=1):
    t = np.linspace(0.0, periods * gait.period, count * periods + 1)
    return t, gait.theta(t), gait.theta_dot(t)


def _error(swimmer, poses, exact):
    return np.max(np.abs(poses[-1] - exact) / [swimmer.length, swimmer.length, 1.0])


def test_with_rates_converges_at_fourth_order():
    exact = _exact_net(SWIMMER, GAIT)
    errors = [
        _error(SWIMMER, predict_history(SWIMMER, *_samples(GAIT, n)).pose, exact) for n in (50, 100)
    ]
    assert errors[1] < 1e-8
    assert errors[0] / errors[1] == pytest.approx(16, rel=0.2)


def test_without_rates_converges():
    exact = _exact_net(SWIMMER, GAIT)
    t, theta, _ = _samples(GAIT, 200)
    assert _error(SWIMMER, predict_history(SWIMMER, t, theta).pose, exact) < 1e-7


def test_history_tracks_the_dense_trajectory_over_periods():
    gait = TravellingWave(4, 0.48, -math.pi / 4, omega=0.5 * math.pi)
    swimmer = Swimmer.prototype_five_link()
    t, theta, rate = _samples(gait, 100, periods=3)  # 100 Hz over 3 periods of 4 s: 400/period
    dense = trajectory(swimmer, gait, periods=3, samples_per_period=100, pose0=(0.5, -0.2, 1.0))
    predicted = predict_history(swimmer, t, theta, rate, pose0=(0.5, -0.2, 1.0))
    np.testing.assert_allclose(predicted.pose, dense.pose, atol=1e-8)


def test_integrator_matches_batch_prediction_sample_by_sample():
    t, theta, rate = _samples(GAIT, 60)
    batch = predict_history(SWIMMER, t, theta, rate, pose0=(1.0, 2.0, 0.3))
    integrator = PoseIntegrator(SWIMMER, (1.0, 2.0, 0.3))
    online = np.array(
        [integrator.step(ti, th, rd) for ti, th, rd in zip(t, theta, rate, strict=True)]
    )
    np.testing.assert_allclose(online, batch.pose, atol=1e-13)


def test_integrator_without_rates_uses_the_chord():
    exact = _exact_net(SWIMMER, GAIT)
    t, theta, _ = _samples(GAIT, 400)
    integrator = PoseIntegrator(SWIMMER)
    for ti, th in zip(t, theta, strict=True):
        integrator.step(ti, th)
    assert _error(SWIMMER, integrator.pose[None], exact) < 1e-4


def test_reset_reanchors_or_restarts():
    t, theta, rate = _samples(GAIT, 40, periods=2)
    half = 40
    integrator = PoseIntegrator(SWIMMER)
    for k in range(half + 1):
        integrator.step(t[k], theta[k], rate[k])
    integrator.reset((5.0, 5.0, 0.0))  # re-anchor, keep integrating from the last sample
    for k in range(half + 1, t.size):
        integrator.step(t[k], theta[k], rate[k])
    step = _exact_net(SWIMMER, GAIT)
    np.testing.assert_allclose(integrator.pose, se2.compose([5.0, 5.0, 0.0], step), atol=1e-6)
    integrator.reset((0.0, 0.0, 0.0), keep_sample=False)
    integrator.step(t[-1] + 10.0, theta[0], rate[0])  # starts afresh: no motion
    np.testing.assert_allclose(integrator.pose, 0.0)


def test_bad_histories():
    t, theta, rate = _samples(GAIT, 10)
    with pytest.raises(HistoryError, match='increasing'):
        predict_history(SWIMMER, t[::-1], theta)
    with pytest.raises(HistoryError, match='shape'):
        predict_history(SWIMMER, t, theta[:, :1])
    with pytest.raises(HistoryError):
        predict_history(SWIMMER, t, theta, rate[:-1])
    integrator = PoseIntegrator(SWIMMER)
    integrator.step(1.0, theta[0])
    with pytest.raises(HistoryError, match='follow'):
        integrator.step(1.0, theta[1])
    with pytest.raises(HistoryError):
        integrator.step(2.0, [math.nan, 0.0])
