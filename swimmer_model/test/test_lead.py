"""The servo-lag lead: a delayed, damped servo commanded with the led gait follows the gait;
the schedule refuses a lead it cannot follow; the per-cycle estimate finds a known lag; the
servo lag file round-trips and refuses what is not one."""

import math
from pathlib import Path

import numpy as np
import pytest

from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.config.servo_lag import ServoLag, load_servo_lag, save_servo_lag
from swimmer_model.control.lag import CycleResponses
from swimmer_model.gait_generator.schedule import GaitSchedule
from swimmer_model.gaits.families import AmplitudeRamp, ThreeLinkHarmonic
from swimmer_model.gaits.values import GaitRefused, GaitSpec, GaitState, Lead

ROBOT = load_robot(
    Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
)
F = 0.5  # [Hz]
LAG = (0.05, 0.04)  # [s] the servos' delay
RATIO = (0.9, 0.95)  # their swing


def servo(command, t: np.ndarray) -> np.ndarray:
    """What a servo of pure delay LAG and gain RATIO (about the offset 0.1) holds."""
    out = np.stack([command(t - LAG[j])[:, j] for j in range(2)], axis=1)
    return 0.1 + np.asarray(RATIO) * (out - 0.1)


def test_the_led_gait_makes_the_servos_hold_the_gait():
    gait = ThreeLinkHarmonic(0.6, 0.5, 0.1, 2 * math.pi * F)
    t = np.linspace(2.0, 6.0, 400)
    plain = servo(gait.theta, t)
    assert np.abs(plain - gait.theta(t)).max() > 0.1  # 2 pi f lag eps: about 0.09 + the gain
    led = Lead(LAG, RATIO).led(gait, 1 / (2 * math.pi))  # this gait's time is seconds
    held = servo(led.theta, t)
    assert np.abs(held - gait.theta(t)).max() < 1e-12
    # And its rates are the derivative of its angles.
    numeric = np.gradient(led.theta(t), t, axis=0)
    assert np.abs(numeric[2:-2] - led.theta_dot(t)[2:-2]).max() < 1e-3


def test_the_schedule_leads_its_setpoints_and_refuses_a_lead_it_cannot_follow():
    schedule = GaitSchedule(ROBOT)
    spec = GaitSpec('harmonic_3link', 0.6, F, 0.5, 0.1, ramp_cycles=1)
    schedule.start(spec)
    schedule.set_lead(Lead(LAG, RATIO))
    shape = AmplitudeRamp(ThreeLinkHarmonic(0.6, 0.5, 0.1), 1)
    for now in np.arange(0.0, 8.0, 0.02):
        point = schedule.step(now)
    assert point.state == GaitState.RUNNING
    s = point.cycle * 2 * math.pi + point.phase
    intended = shape.theta(s)
    ahead = [shape.theta(s + 2 * math.pi * F * lag)[j] for j, lag in enumerate(LAG)]
    expected = 0.1 + (np.asarray(ahead) - 0.1) / np.asarray(RATIO)
    assert point.position == pytest.approx(expected, abs=1e-12)
    assert np.abs(point.position - intended).max() > 0.02
    for bad, key in (
        (Lead((0.3, 0.0), (1.0, 1.0)), 'beyond'),  # longer than a servo lag
        (Lead((0.0, 0.0), (0.4, 1.0)), 'outside'),  # a servo that hardly moves
        (Lead((0.0,), (1.0,)), '2 lags'),
        (Lead((0.0, 0.0), (0.5, 0.5)), 'limits'),  # 0.7 / 0.5 + 0.1 rad: beyond 1.2 rad
    ):
        with pytest.raises(GaitRefused, match=key):
            schedule.set_lead(bad)
        assert schedule.lead == Lead(LAG, RATIO)  # nothing changed


def test_each_whole_running_cycle_gives_the_servos_response():
    gait = ThreeLinkHarmonic(0.6, 0.5, 0.1, 2 * math.pi * F)
    responses = CycleResponses()
    estimates = []
    for t in np.arange(0.0, 8.0, 0.02):  # 50 Hz setpoints
        for m in np.arange(t, t + 0.02, 0.01):  # 100 Hz mocap of the servos
            responses.measure(m, servo(gait.theta, np.array([m]))[0])
        cycle = int(t * F)
        estimate = responses.command(t, gait.theta(t), 'g-1', cycle, cycle >= 1, F)
        if estimate is not None:
            estimates.append(estimate)
    assert len(estimates) == 2  # cycles 1 and 2 are whole and running; 0 is the ramp's
    assert estimates[-1].lag == pytest.approx(LAG, abs=2e-3)
    assert estimates[-1].ratio == pytest.approx(RATIO, abs=5e-3)


def test_the_servo_lag_file_round_trips_and_refuses_what_is_not_one(tmp_path):
    path = tmp_path / 'robot' / 'servo_lag.yaml'
    lag = ServoLag(
        joints=['joint_1', 'joint_2'], lag=[0.05, 0.04], ratio=[0.9, 0.95], frequency=F, windows=3
    )
    save_servo_lag(path, lag)
    assert load_servo_lag(path) == lag
    assert [p.name for p in path.parent.iterdir()] == ['servo_lag.yaml']  # no temporary left
    path.write_text(
        'servo_lag: {joints: [joint_1], lag: [0.05], ratio: [0.9], frequncy: 0.5, windows: 1}'
    )
    with pytest.raises(ConfigError, match='frequncy'):
        load_servo_lag(path)
