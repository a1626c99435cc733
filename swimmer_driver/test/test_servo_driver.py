"""The servo driver without ROS (`servo.driver.Driver`) on a loop:// port and a fake clock:
start errors, setpoints dropped by joint names or refused by the gate and counted, clamps,
the arm and bind requests and their refusals, the diagnostics values and health."""

import math
import re
from pathlib import Path

import pytest

from swimmer_driver.servo.driver import Driver
from swimmer_driver.servo.driver_status import Level
from swimmer_driver.servo.parameters import ServoDriverParams

CALIBRATION_PATH = (
    Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'servos_3link.yaml'
)
JOINTS = ['joint_1', 'joint_2']


class FakeClock:
    def __init__(self) -> None:
        self.t = 10.0

    def __call__(self) -> float:
        return self.t


def driver(clock=None, **values) -> Driver:
    params = ServoDriverParams().model_dump() | {
        'calibration': str(CALIBRATION_PATH),
        'port': 'loop://',
        'watchdog_timeout': 1.0,
        **values,
    }
    return Driver(params, '/swimmer', lambda _: None, print, print, clock or FakeClock())


def test_start_errors_are_value_errors_of_one_line(tmp_path):
    with pytest.raises(ValueError, match='^parameter port is required$'):
        driver(port='')
    far = tmp_path / 'servos.yaml'
    far.write_text(CALIBRATION_PATH.read_text().replace('channel: 1,', 'channel: 5,'))
    with pytest.raises(
        ValueError, match=f'^{re.escape(str(far))}: channel 5 needs dsm_channels >= 6$'
    ):
        driver(calibration=str(far), dsm_channels=4)
    with pytest.raises(
        ValueError, match=f'^cannot open port {re.escape(str(tmp_path / "no_tty"))}: '
    ):
        driver(port=str(tmp_path / 'no_tty'))


def test_setpoints_dropped_clamped_and_counted():
    clock = FakeClock()
    d = driver(clock, arm_on_start=True)
    assert d.core.armed
    assert d.take_setpoint(JOINTS, '', 1, [0.1, 0.1], 5.0) == 'setpoint dropped: stale'
    assert d.take_setpoint(JOINTS, '', 1, [2.0, -0.5], 0.0) == (
        'setpoint clamped to the joint limits (1 joints)'
    )
    bad = (
        [([math.nan, 0.1], JOINTS, 0.0)] * 5
        + [([0.1, math.inf], JOINTS, 0.0)] * 2
        + [([0.1, 0.1, 0.1], JOINTS, 0.0)] * 4
        + [([0.1, 0.1], ['joint_a', 'joint_b'], 0.0)] * 3
        + [([0.1, 0.1], JOINTS, 0.05)] * 2  # older than the last accepted one
    )
    frames = []
    d.pump.on_written = frames.append
    for _ in range(30):  # to the clamped pose at the rate limit
        clock.t += 0.01
        d.take_setpoint(JOINTS, '', 1, [2.0, -0.5], 0.0)
        d.pump.send()
    clamped = d.calibration.angles_to_channels([2.0, -0.5]).channels
    assert clamped[:2] == (1728, 730)  # joint_1 at its upper limit 1.2 rad = 1024 + 587 * 1.2
    assert frames[-1].frame.channels == clamped
    bad_start = len(frames)
    for positions, names, age in bad:
        clock.t += 0.01
        assert d.take_setpoint(names, '', 1, positions, age).startswith('setpoint dropped: ')
        d.take_setpoint(JOINTS, '', 1, [2.0, -0.5], 0.0)  # keeps the watchdog fresh
        d.pump.send()
    assert {w.frame.channels for w in frames[bad_start:]} == {clamped}  # the bad ones moved nothing
    assert max(w.frame.channels[0] for w in frames) == 1728
    assert min(w.frame.channels[1] for w in frames) == 730
    values = d.status.values()
    assert values['setpoints'] == 1 + 30 + len(bad)
    assert {
        k: values[k]
        for k in (
            'drops_non_finite',
            'drops_wrong_length',
            'drops_joint_names',
            'drops_stale',
            'drops_out_of_order',
            'clamps',
        )
    } == {
        'drops_non_finite': 7,
        'drops_wrong_length': 4,
        'drops_joint_names': 3,
        'drops_stale': 1,
        'drops_out_of_order': 2,
        'clamps': values['setpoints'],
    }
    assert values['drops'] == len(bad) + 1


def test_setpoint_rates_beyond_the_rate_limits_are_clamped_said_and_counted():
    clock = FakeClock()
    d = driver(clock, arm_on_start=True)
    assert d.take_setpoint(JOINTS, '', 1, [0.3, 0.0], 0.0, [1e6, 0.0]) == (
        'setpoint rates clamped to the joint rate limits (1 joints)'
    )
    assert d.take_setpoint(JOINTS, '', 1, [0.3, 0.0], 0.0, [6.0, -6.0]) is None
    clock.t += 1.0
    assert d.status.values()['rate_clamps'] == 1


def test_the_gate_refuses_other_sources_and_the_core_counts_them():
    clock = FakeClock()
    d = driver(clock, gait_source='run-1')
    assert d.take_setpoint(JOINTS, 'run-2/x', 1, [0.1, 0.1], 0.0) == (
        "setpoint refused: foreign_gait (gait id 'run-2/x')"
    )
    d.gate.note_publishers([('console', '/')])
    assert d.take_setpoint(JOINTS, '', 2, [0.1, 0.1], 0.0) == (
        "setpoint refused: foreign_publisher (gait id '')"
    )
    assert d.take_setpoint(JOINTS, 'run-1/x', 2, [0.1, 0.1], 0.0) is None
    clock.t += 1.0
    values = d.status.values()
    assert (values['drops_foreign_gait'], values['drops_foreign_publisher']) == (1, 1)
    assert values['foreign_publishers'] == 1
    assert d.status.health() == (Level.WARN, 'refusing setpoints from /console')


def test_arm_and_bind_requests_and_their_refusals():
    d = driver()
    assert d.arm(True) == (True, 'armed', 'armed', False)
    assert d.bind() == (False, 'armed: disarm (arm false) first', '', False)
    assert d.arm(False).message == 'disarmed: returning to neutral'
    clock = FakeClock()
    outside = driver(clock, allow_external_commands=False)
    arm, bind = outside.arm(True), outside.bind()
    assert not arm.success and not bind.success and arm.warn and bind.warn
    assert arm.message == (
        'refused: this session does not take arm requests from outside '
        '(ros.allow_external_commands)'
    )
    assert arm.log == f'arm(True) {arm.message}' and bind.log.startswith('bind refused: ')
    assert not outside.core.armed
    clock.t += 1.0
    values = outside.status.values()
    assert (values['refused_arm_requests'], values['refused_bind_requests']) == (1, 1)


def test_diagnostics_values_and_health():
    clock = FakeClock()
    d = driver(clock)
    assert d.status.health() == (Level.OK, 'disarmed: neutral')
    for _ in range(10):
        d.pump.send()
    clock.t += 0.5
    values = d.status.values()
    assert list(values)[:3] == ['armed', 'connected', 'frame_rate']
    assert values['frame_rate'] == 20.0 and values['frames_written'] == 10
    assert values['missed_deadlines'] == 0 and values['setpoint_age'] == math.inf
    d.arm(True)
    assert d.status.health() == (Level.WARN, 'armed, no fresh setpoints: neutral')
    d.take_setpoint(JOINTS, '', 1, [0.1, 0.1], 0.0)
    assert d.status.health() == (Level.OK, 'armed, following setpoints')
    clock.t += 1.5
    d.pump.send()
    assert d.status.trip_warning() == (
        'setpoint watchdog: no setpoint for 1.0 s, returning to neutral'
    )
    assert d.status.trip_warning() is None
    d.link.close()
    d.link._next_attempt = math.inf  # no reopen: the port stays down
    d.link.last_error = 'gone'
    assert d.status.health() == (Level.ERROR, 'port down: gone')
