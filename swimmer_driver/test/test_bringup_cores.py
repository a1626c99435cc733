"""The bring-up cores without a rig: the simulated receiver's binding and telemetry, the bind
sequence, the rig's truth, and the calibration fit on joint angles the simulated servos
produce (their own dynamics, a play operator for the gears: nothing the fit computed)."""

import math

import numpy as np
import pytest

from swimmer_driver.servo.bind_sequence import BindOutcome, BindPlan, BindRequests, BindSequence
from swimmer_driver.servo.calibration import Calibration, JointCalibration
from swimmer_driver.servo.calibration_fit import (
    CalibrationPlan,
    FitRefused,
    ServoProfile,
    fit_servo,
)
from swimmer_driver.servo.multi import FRAME_PERIOD, MultiFrame, encode_frame
from swimmer_driver.servo.telemetry import (
    StatusFlags,
    TelemetryDecoder,
    TelemetryType,
)
from swimmer_driver.sim.rig import RigSettings, RigWiring
from swimmer_driver.sim.schema import SimConfig
from swimmer_driver.sim.servos import HS5685MH, ServoBank, ServoErrors
from swimmer_driver.sim.transmitter import SimReceiver
from swimmer_model.config.schema import ConfigError, validate

JOINTS = tuple(
    JointCalibration(
        name=f'joint_{k + 1}',
        channel=k,
        neutral=1024,
        counts_per_rad=587.0,
        lower=-1.2,
        upper=1.2,
        max_rate=6.0,
    )
    for k in range(2)
)
CALIBRATION = Calibration(JOINTS)
MOCAP_PERIOD = 0.01  # [s]


def frame(angles, rx_num=0, bind=False) -> bytes:
    channels = CALIBRATION.angles_to_channels(angles).channels
    return encode_frame(MultiFrame(channels, rx_num=rx_num, bind=bind))


def receiver(rx_num):
    servos = ServoBank(CALIBRATION.names, clock=lambda: 0.0)
    replies = bytearray()
    return SimReceiver(CALIBRATION, servos, rx_num=rx_num, telemetry=replies.extend), replies


def test_unbound_receiver_ignores_frames_until_a_bind_then_follows_only_that_module():
    rx, replies = receiver(None)
    for k in range(20):
        rx.feed(frame([0.3, -0.2]), 0.01 * k)
    assert rx.counters.frames == 0 and rx.counters.ignored == 20
    assert np.allclose(rx.servos.angles(0.5), 0.0)  # failsafe: the servos hold
    for k in range(60):  # the bind window: the module's status says it is binding
        rx.feed(frame([0.0, 0.0], rx_num=2, bind=True), 0.3 + 0.011 * k)
    assert rx.rx_num == 2 and rx.counters.binds == 1
    rx.feed(frame([0.3, -0.2], rx_num=0), 0.97)  # another module's RX number: ignored
    assert rx.counters.frames == 0
    for k in range(60):
        rx.feed(frame([0.3, -0.2], rx_num=2), 0.98 + 0.011 * k)
    assert rx.counters.frames == 60
    assert np.allclose(rx.servos.angles(2.5), [0.3, -0.2], atol=0.006)  # deadband 0.005
    messages = TelemetryDecoder().feed(bytes(replies))
    kinds = [m.kind for m in messages]
    assert TelemetryType.DSM_BIND in kinds
    assert any(m.status is not None and m.status & StatusFlags.BINDING for m in messages)


def test_bound_receiver_ignores_a_bind_for_another_number():
    rx, replies = receiver(1)
    rx.feed(frame([0.0, 0.0], rx_num=4, bind=True), 0.0)
    assert rx.rx_num == 1
    assert TelemetryType.DSM_BIND not in [m.kind for m in TelemetryDecoder().feed(bytes(replies))]


def test_bind_sequence_frames_and_outcomes():
    template = MultiFrame(CALIBRATION.neutral_channels(), rx_num=3)
    plan = BindPlan(window=1.0, listen=0.5)
    seq = BindSequence(template, plan, 10.0)
    assert seq.frame(10.5).bind and not seq.frame(11.2).bind and seq.frame(11.6) is None
    assert seq.frame(10.5).rx_num == 3
    assert seq.outcome is BindOutcome.NO_TELEMETRY
    requests = BindRequests(plan)
    requests.begin(template, 0.0)
    # a status with the binding flag, split across reads, then noise: no answer yet
    requests.receive(b'\x00MP\x01\x05\x0f')
    requests.receive(b'\x01\x03\x03\x14junk')
    assert requests.frame(1.6) is None and requests.wait(0.1).outcome is BindOutcome.NO_ANSWER
    requests.begin(template, 0.0)
    requests.receive(b'MP\x05\x0a' + bytes(10))
    assert requests.frame(0.2).bind
    requests.frame(2.0)
    assert requests.wait(0.1).outcome is BindOutcome.ANSWERED


def test_rig_errors_are_one_line():
    def refused(data, calibration=None):
        context = {'calibration': calibration} if calibration else None
        with pytest.raises(ConfigError) as info:
            validate(SimConfig, {'rig': data}, 'session.yaml', context=context)
        assert len(info.value.problems) == 1
        return str(info.value.problems[0])

    servo = {'channel': 0, 'neutral': 1024, 'counts_per_rad': 5}
    line = refused({'servos': {'joint_1': {**servo, 'sign': 2}}})
    assert line.startswith('session.yaml: rig.servos.joint_1.sign: 2 is not one of the choices')
    line = refused({'servos': {'joint_9': servo}}, CALIBRATION)
    assert line.startswith('session.yaml: rig.servos.joint_9: is not a joint')
    assert 'joint_1, joint_2' in line
    line = refused({'servos': {'joint_2': servo}}, CALIBRATION)  # joint_1 is on 0 too
    assert 'rig.servos: two joints on channel 0' in line
    assert "unknown key (did you mean 'servos'?)" in refused({'servo': {}})
    with pytest.raises(ValueError, match='not a joint'):
        RigWiring(validate(RigSettings, {'servos': {'joint_9': servo}}, 'rig'), CALIBRATION)


def simulate(profile: ServoProfile, truth: dict, noise: float = 0.0, seed: int = 0):
    """Drive the simulated servo (its dynamics, deadband, gear play) through the profile as
    frames would, sample the joint at the mocap rate, add measurement noise."""
    play = ServoErrors((0.0,), (1.0,), (truth['backlash'],))
    servos = ServoBank(('joint',), HS5685MH, errors=play, clock=lambda: 0.0)
    joint = servos.angles
    sent, times, angles = [], [], []
    t, next_frame = 0.0, 0.0
    rng = np.random.default_rng(seed)
    while t <= profile.duration:
        if t >= next_frame:
            value = int(round(profile(t)))
            sent.append((t, value))
            shaft = truth['sign'] * (value - truth['neutral']) / truth['counts']
            servos.command([shaft], t)
            next_frame += FRAME_PERIOD
        times.append(t + 0.005)  # the mocap sees it a little later
        angles.append(joint(t)[0] + rng.normal(0.0, noise))
        t += MOCAP_PERIOD / 2
    return np.array(sent, float), np.array(times), np.array(angles)[:, None]


@pytest.mark.parametrize(
    'truth',
    [
        {'neutral': 1052.4, 'counts': 560.0, 'sign': 1, 'backlash': 0.0},
        {'neutral': 1003.7, 'counts': 610.0, 'sign': -1, 'backlash': 0.02},
    ],
)
def test_fit_recovers_the_servo(truth):
    plan = CalibrationPlan(hold=0.5, steps=3, sine_period=3.0)
    profile = ServoProfile(plan, JOINTS[0])
    sent, times, angles = simulate(profile, truth, noise=0.0005)
    fit = fit_servo(profile, 0, 0.0, sent, times, angles)
    true_counts = truth['sign'] * truth['counts']
    assert abs(fit.neutral - truth['neutral']) / truth['counts'] < 0.005 / 2  # [rad]
    assert abs(fit.counts_per_rad / true_counts - 1) < 0.005
    # the gears' play plus twice the servo's deadband: lost motion on a reversal
    lost = truth['backlash'] + 2 * HS5685MH.deadband
    assert fit.backlash == pytest.approx(lost, abs=0.003)
    assert fit.deadband <= 1.0 / truth['counts'] + 1e-9  # steps of one count move it
    # servo time constant plus the mocap's delay, within a frame
    assert HS5685MH.time_constant < fit.lag < HS5685MH.time_constant + 0.005 + 2 * FRAME_PERIOD
    assert 0 < fit.neutral_sd < 1.0 and 0 < fit.lag_sd < 0.01
    assert abs(fit.neutral - truth['neutral']) < 4 * fit.neutral_sd + 0.05


def test_fit_refuses_a_joint_that_is_no_linear_servo():
    plan = CalibrationPlan(hold=0.5, steps=3, sine_period=3.0)
    profile = ServoProfile(plan, JOINTS[0])
    sent, times, angles = simulate(
        profile, {'neutral': 1024, 'counts': 587.0, 'sign': 1, 'backlash': 0.0}
    )
    bent = angles + 0.3 * np.sin(angles * 8.0) ** 2  # a binding linkage
    with pytest.raises(FitRefused, match='RMS'):
        fit_servo(profile, 0, 0.0, sent, times, bent)
    with pytest.raises(FitRefused, match='moved no joint'):
        fit_servo(profile, 0, 0.0, sent, times, angles * 0.0)


def test_plan_stays_within_half_the_limits_and_moves_slowly():
    plan = CalibrationPlan()
    joint = JOINTS[0]
    profile = ServoProfile(plan, joint)
    t = np.arange(0.0, profile.duration, 0.005)
    c = np.array([profile(x) for x in t])
    angle = (c - joint.neutral) / joint.counts_per_rad
    assert np.max(np.abs(angle)) <= 0.5 * 1.2 + 1e-3
    assert np.max(np.abs(np.diff(angle)) / 0.005) <= plan.rate * 1.01 + 1e-9
    assert math.isclose(profile(0.0), joint.neutral)
