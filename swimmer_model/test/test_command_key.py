"""The session's command key: made private, refused when it is not, and tags that change
with every field a command carries and with the key."""

import os
import stat

import pytest

from swimmer_model.trust.command_key import (
    KEY_BYTES,
    TAG_BYTES,
    CommandKeyError,
    CommandSigner,
    create_key,
    load_key,
)

SETPOINT = dict(
    stamp_ns=1_700_000_000_123_456_789,
    names=['joint_1', 'joint_2'],
    position=[0.3, -0.2],
    velocity=[0.1, 0.0],
    gait_id='run/1',
    cycle=4,
    state=2,
)
MODULATION = dict(
    stamp_ns=5, gait_id='run/1', cycle=3, amplitude=0.7, phase=1.2, offset=0.1, stop=False
)


def test_a_new_key_is_private_random_and_never_overwrites(tmp_path):
    path = create_key(tmp_path / 'command.key')
    assert stat.S_IMODE(path.stat().st_mode) == 0o600
    key = load_key(path)
    assert len(key) == KEY_BYTES
    assert load_key(create_key(tmp_path / 'other.key')) != key
    with pytest.raises(CommandKeyError, match='cannot create'):
        create_key(path)
    assert load_key(path) == key  # the first key is still there


@pytest.mark.parametrize(
    ('content', 'mode', 'message'),
    [
        ('ab' * KEY_BYTES, 0o644, 'readable by others'),
        ('ab' * KEY_BYTES, 0o640, 'readable by others'),
        ('ab' * (KEY_BYTES - 1), 0o600, 'not a command key'),
        ('not hex at all', 0o600, 'not a command key'),
    ],
)
def test_a_key_file_that_cannot_be_trusted_is_refused_in_one_line(tmp_path, content, mode, message):
    path = tmp_path / 'command.key'
    path.write_text(content)
    os.chmod(path, mode)
    with pytest.raises(CommandKeyError, match=message) as error:
        load_key(path)
    assert str(path) in str(error.value) and '\n' not in str(error.value)


def test_a_missing_key_file_is_refused_in_one_line(tmp_path):
    with pytest.raises(CommandKeyError, match='cannot read'):
        load_key(tmp_path / 'absent.key')


@pytest.mark.parametrize(
    ('field', 'value'),
    [
        ('stamp_ns', SETPOINT['stamp_ns'] + 1),
        ('names', ['joint_2', 'joint_1']),
        ('position', [0.3, -0.2000001]),
        ('velocity', [0.1, 1e6]),
        ('gait_id', 'run/2'),
        ('cycle', 5),
        ('state', 3),
    ],
)
def test_a_setpoint_tag_covers_every_field_that_moves_the_servos(field, value):
    signer = CommandSigner(bytes(range(KEY_BYTES)))
    tag = signer.setpoint_tag(**SETPOINT)
    assert len(tag) == TAG_BYTES
    assert signer.setpoint_tag(**SETPOINT) == tag  # deterministic
    assert not signer.matches(tag, signer.setpoint_tag(**{**SETPOINT, field: value}))


@pytest.mark.parametrize(
    ('field', 'value'),
    [
        ('stamp_ns', 6),
        ('gait_id', 'x/1'),
        ('cycle', 4),
        ('amplitude', 0.8),
        ('phase', -1.2),
        ('offset', 0.0),
        ('stop', True),
    ],
)
def test_a_modulation_tag_covers_every_field(field, value):
    signer = CommandSigner(bytes(KEY_BYTES))
    tag = signer.modulation_tag(**MODULATION)
    assert signer.matches(list(tag), signer.modulation_tag(**MODULATION))  # as ROS gives it
    assert not signer.matches(tag, signer.modulation_tag(**{**MODULATION, field: value}))


def test_another_key_or_an_empty_tag_never_matches():
    ours, theirs = CommandSigner(bytes(KEY_BYTES)), CommandSigner(bytes([1]) * KEY_BYTES)
    expected = ours.setpoint_tag(**SETPOINT)
    assert not ours.matches(theirs.setpoint_tag(**SETPOINT), expected)
    assert not ours.matches(b'', expected)
    # a setpoint's tag is no modulation's: the kinds are kept apart
    assert ours.setpoint_tag(**SETPOINT) != ours.modulation_tag(**MODULATION)
