"""The report's fast CDR decoders against rclpy's serialization: every field they read, for
messages whose strings and arrays put every later field at every alignment."""

import random
import struct

import pytest
from mcap.records import Schema
from rclpy.serialization import serialize_message
from swimmer_msgs.msg import Gait, JointSetpoints, SwimmerState

from swimmer_model.recording.message_schemas import MessageDefinitions
from swimmer_model.recording.swimmer_cdr import fast_decoder

DEFINITIONS = MessageDefinitions()


def decoder_for(type_name: str):
    definition = DEFINITIONS.get(type_name)
    schema = Schema(
        id=1, name=type_name, encoding=definition.encoding, data=definition.text.encode()
    )
    decode = fast_decoder(schema)
    assert decode is not None, type_name
    return decode


def text(rng: random.Random) -> str:
    return ''.join(rng.choice('abcdefgh_/') for _ in range(rng.randrange(0, 10)))


def floats(rng: random.Random, n: int) -> list[float]:
    return [rng.uniform(-10, 10) for _ in range(n)]


@pytest.mark.parametrize('seed', range(40))
def test_fast_decoders_read_what_rclpy_wrote(seed):
    rng = random.Random(seed)
    n = rng.randrange(0, 6)
    state = SwimmerState(
        frame_number=rng.randrange(2**40),
        valid=rng.random() < 0.5,
        joint_names=[text(rng) for _ in range(n)],
        joint_angles=floats(rng, n),
        joint_rates=floats(rng, rng.randrange(0, 6)),
    )
    state.header.stamp.sec, state.header.stamp.nanosec = rng.randrange(2**31), 999_999_999
    state.header.frame_id = text(rng)
    state.body_pose.x, state.body_pose.y, state.body_pose.theta = floats(rng, 3)
    state.body_velocity.linear.x = 7.0  # skipped, but it must not shift what follows
    got = decoder_for('swimmer_msgs/msg/SwimmerState')(serialize_message(state))
    assert (got.header.stamp.sec, got.header.stamp.nanosec, got.header.frame_id) == (
        state.header.stamp.sec,
        999_999_999,
        state.header.frame_id,
    )
    assert (got.frame_number, got.valid) == (state.frame_number, state.valid)
    assert (got.body_pose.x, got.body_pose.y, got.body_pose.theta) == (
        state.body_pose.x,
        state.body_pose.y,
        state.body_pose.theta,
    )
    assert list(got.joint_names) == list(state.joint_names)
    assert list(got.joint_angles) == list(state.joint_angles)
    assert list(got.joint_rates) == list(state.joint_rates)

    gait = Gait(
        family=rng.randrange(3),
        amplitude=rng.random(),
        frequency=rng.random(),
        phase=rng.random(),
        offset=rng.random(),
        amplitudes=floats(rng, rng.randrange(0, 4)),
        phases=floats(rng, rng.randrange(0, 4)),
        offsets=floats(rng, rng.randrange(0, 4)),
        ramp_cycles=rng.randrange(2**32),
        cycles=rng.randrange(2**32),
    )
    setpoint = JointSetpoints(
        name=[text(rng) for _ in range(n)],
        position=floats(rng, n),
        velocity=floats(rng, rng.randrange(0, 6)),
        phase=rng.random(),
        cycle=rng.randrange(2**32),
        gait_id=text(rng),
        state=rng.randrange(5),
        gait=gait,
    )
    setpoint.header.frame_id = text(rng)
    got = decoder_for('swimmer_msgs/msg/JointSetpoints')(serialize_message(setpoint))
    for key in ('phase', 'cycle', 'gait_id', 'state'):
        assert getattr(got, key) == getattr(setpoint, key), key
    for key in ('name', 'position', 'velocity'):
        assert list(getattr(got, key)) == list(getattr(setpoint, key)), key
    for key in ('family', 'amplitude', 'frequency', 'phase', 'offset', 'ramp_cycles', 'cycles'):
        assert getattr(got.gait, key) == getattr(gait, key), key
    for key in ('amplitudes', 'phases', 'offsets'):
        assert list(getattr(got.gait, key)) == list(getattr(gait, key)), key


def test_a_truncated_message_raises_and_decodes_nothing_wrong():
    state = SwimmerState(joint_names=['joint_1', 'joint_2'], joint_angles=[0.1, 0.2])
    state.joint_rates = [0.3, 0.4]
    data = serialize_message(state)
    decode = decoder_for('swimmer_msgs/msg/SwimmerState')
    read = data.index(struct.pack('<2d', 0.3, 0.4)) + 16  # the end of the fields it reads
    assert list(decode(data[:read]).joint_rates) == [0.3, 0.4]
    for end in range(read - 1, 4, -3):
        with pytest.raises(Exception):  # noqa: B017, PT011 struct.error, ValueError, IndexError
            decode(data[:end])
