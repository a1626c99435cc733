"""Servo calibration: the shipped YAMLs, the radian <-> channel mapping, clamping, errors."""

from pathlib import Path

import numpy as np
import pytest
import yaml

from swimmer_driver.servo.calibration import calibration_from_mapping, load_calibration
from swimmer_model.config.schema import ConfigError as CalibrationError

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
JOINT = {
    'name': 'joint_1',
    'channel': 0,
    'neutral': 1024,
    'counts_per_rad': 587.0,
    'lower': -1.2,
    'upper': 1.2,
    'max_rate': 6.0,
}


def mapping(*joints):
    return {'servo_calibration': {'joints': [dict(JOINT, **j) for j in joints]}}


@pytest.mark.parametrize('links', [3, 5])
def test_shipped_calibration_matches_robot(links):
    calibration = load_calibration(CONFIG / f'servos_{links}link.yaml')
    robot = yaml.safe_load((CONFIG / f'robot_{links}link.yaml').read_text())['robot']
    assert [(j.name, j.lower, j.upper, j.max_rate) for j in calibration.joints] == [
        (j['name'], j['lower'], j['upper'], j['max_rate']) for j in robot['joints']
    ]
    for joint in calibration.joints:
        low, high = joint.channel_range
        assert 204 <= low < joint.neutral < high <= 1843


def test_shipped_channel_ranges():
    three = load_calibration(CONFIG / 'servos_3link.yaml')
    assert [j.channel_range for j in three.joints] == [(320, 1728)] * 2  # 1024 -/+ 587*1.2
    five = load_calibration(CONFIG / 'servos_5link.yaml')
    assert [j.channel for j in five.joints] == [0, 1, 3, 4]
    assert [j.channel_range for j in five.joints] == [(437, 1611)] * 4


def test_radians_to_channel_and_back():
    joint = calibration_from_mapping(mapping({})).joints[0]
    assert joint.to_channel(0.0) == (1024, False)
    assert joint.to_channel(0.25) == (1171, False)  # 1024 + 146.75
    assert joint.to_channel(-0.25) == (877, False)  # 1024 - 146.75
    assert joint.to_angle(1171) == pytest.approx((1171 - 1024) / 587.0)
    for angle in np.linspace(-1.2, 1.2, 41):
        assert abs(joint.to_angle(joint.to_channel(angle)[0]) - angle) <= 0.5 / 587.0


def test_clamping_is_reported():
    joint = calibration_from_mapping(mapping({})).joints[0]
    assert joint.to_channel(2.0) == (1728, True)
    assert joint.to_channel(-5.0) == (320, True)
    assert joint.to_channel(1.2) == (1728, False)
    assert joint.clamp(1.3) == (1.2, True)
    with pytest.raises(ValueError, match='NaN'):
        joint.to_channel(float('nan'))


def test_negative_counts_per_radian_reverses_sense():
    joint = calibration_from_mapping(
        mapping({'counts_per_rad': -500.0, 'neutral': 1000, 'lower': -0.5, 'upper': 1.0})
    ).joints[0]
    assert joint.to_channel(0.2) == (900, False)
    assert joint.channel_range == (500, 1250)
    assert joint.to_channel(3.0) == (500, True)  # upper limit = lowest channel value
    assert joint.to_angle(900) == pytest.approx(0.2)


def test_all_channels_and_limits():
    calibration = calibration_from_mapping(
        mapping({}, {'name': 'joint_2', 'channel': 5, 'counts_per_rad': -587.0})
    )
    command = calibration.angles_to_channels([0.5, 3.0])
    expected = [1024] * 16
    expected[0], expected[5] = round(1024 + 293.5), 320
    assert command.channels == tuple(expected)
    assert command.clamped == (False, True)
    assert calibration.neutral_channels() == (1024,) * 16
    limits = calibration.channel_limits()
    assert limits[0] == limits[5] == (320, 1728)
    assert limits[1] == (0, 2047)
    np.testing.assert_allclose(
        calibration.channels_to_angles(command.channels), [294 / 587.0, 1.2], atol=1e-3
    )
    with pytest.raises(ValueError, match='need 2 angles'):
        calibration.angles_to_channels([0.1])


def write(tmp_path, text):
    path = tmp_path / 'servos.yaml'
    path.write_text(text)
    return path


def test_missing_file_names_the_file(tmp_path):
    path = tmp_path / 'absent.yaml'
    with pytest.raises(CalibrationError, match=f'{path}: cannot read'):
        load_calibration(path)


def test_broken_yaml_names_the_file(tmp_path):
    path = write(tmp_path, 'servo_calibration:\n  joints: [\n')
    with pytest.raises(CalibrationError, match=f'{path}:3: not valid YAML'):
        load_calibration(path)


@pytest.mark.parametrize(
    ('text', 'message'),
    [
        ('other: 1\n', 'servo_calibration: missing'),
        ('servo_calibration: {}\n', 'servo_calibration.joints: missing'),
        ('servo_calibration: {joints: []}\n', 'servo_calibration.joints: .* too few entries'),
        ('servo_calibration: {joints: [], colour: red}\n', 'servo_calibration.colour: unknown key'),
        (
            'servo_calibration:\n  joints:\n'
            '    - {name: a, channel: 0, neutral: 1024, counts_per_rad: 587, lower: -1,'
            ' upper: 1, max_rate: 6}\n'
            '    - {name: b, channel: 1, neutral: 1024, lower: -1, upper: 1, max_rate: 6}\n',
            r'joints\[1\]\.counts_per_rad: missing',
        ),
    ],
)
def test_missing_keys_name_file_and_key(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(CalibrationError, match=message) as info:
        load_calibration(path)
    assert str(info.value).startswith(str(path))


@pytest.mark.parametrize(
    ('change', 'message'),
    [
        ({'channel': 'one'}, r"joints\[0\]\.channel: 'one' is not an integer"),
        ({'channel': 1.0}, r'joints\[0\]\.channel: 1.0 is not an integer'),
        ({'neutral': True}, r'joints\[0\]\.neutral: True is not an integer'),
        ({'counts_per_rad': '587'}, r"joints\[0\]\.counts_per_rad: '587' is not a number"),
        ({'channel': 16}, r'channel: 16 is out of range; allowed: an integer in \[0, 15\]'),
        ({'neutral': 100}, r'neutral: 100 is out of range; allowed: .* \[204, 1843\] counts'),
        ({'counts_per_rad': 0.0}, 'counts_per_rad: is 0'),
        ({'counts_per_rad': 800.0}, 'counts_per_rad: the limits map to channel values 64..1984'),
        ({'lower': 0.1}, r'lower: 0.1 is out of range; allowed: a number in \[-3.14159, 0\] rad'),
        ({'max_rate': -1.0}, r'max_rate: -1.0 is out of range; allowed: a number in \(0, 100\]'),
        ({'max_rate': float('inf')}, 'max_rate: inf is not finite'),
        ({'unit': 'deg'}, r'joints\[0\]\.unit: unknown key'),
    ],
)
def test_bad_values_name_the_key(change, message):
    with pytest.raises(CalibrationError, match=message) as info:
        calibration_from_mapping(mapping(change), 'robot.yaml')
    assert str(info.value).startswith('robot.yaml: servo_calibration.joints[0]')


def test_duplicate_channels_and_names():
    with pytest.raises(CalibrationError, match='servo_calibration.joints: channel 0 appears twice'):
        calibration_from_mapping(mapping({}, {'name': 'joint_2'}))
    with pytest.raises(
        CalibrationError, match="servo_calibration.joints: name 'joint_1' appears twice"
    ):
        calibration_from_mapping(mapping({}, {'channel': 1}))


def test_measured_keys_and_the_fit_section():
    """What `swimmer_bringup.calibrate` writes: measured backlash, deadband and lag per
    joint, and the run's `fit` section; absent means 0, anything else is refused."""
    measured = {'backlash': 0.03, 'deadband': 0.0017, 'lag': 0.052}
    fit = {
        'previous': 'servos_3link.yaml',
        'date': '2026-12-15T22:00:00',
        'uncertainty': {'joint_1': {'neutral': 0.4, 'lag': 0.001, 'deadband': None}},
    }
    data = mapping(measured)
    data['servo_calibration']['fit'] = fit
    joint = calibration_from_mapping(data).joints[0]
    assert (joint.backlash, joint.deadband, joint.lag) == (0.03, 0.0017, 0.052)
    plain = calibration_from_mapping(mapping({})).joints[0]
    assert (plain.backlash, plain.deadband, plain.lag) == (0.0, 0.0, 0.0)
    for change, message in [
        ({'backlash': -0.01}, r'joints\[0\]\.backlash: -0.01 is out of range; allowed: .* rad'),
        ({'lag': 'slow'}, r"joints\[0\]\.lag: 'slow' is not a number"),
    ]:
        with pytest.raises(CalibrationError, match=message):
            calibration_from_mapping(mapping(change))
    for bad, message in [
        ({'from': 'x'}, r'fit\.from: unknown key'),
        ({'uncertainty': {'joint_9': {}}}, r'fit\.uncertainty\.joint_9: is not a joint'),
        ({'uncertainty': {'joint_1': {'neutral': -1}}}, r'neutral: -1 is out of range'),
    ]:
        data = mapping({})
        data['servo_calibration']['fit'] = {**fit, **bad}
        with pytest.raises(CalibrationError, match=message) as info:
            calibration_from_mapping(data, 'fitted.yaml')
        assert len(info.value.problems) == 1
