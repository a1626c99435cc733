"""Concatenated ros2msg definitions as rosbag2 writes them, header stamps, offered QoS."""

from pathlib import Path

import pytest
from ament_index_python.packages import get_package_share_directory
from mcap_ros2._dynamic import generate_dynamic
from rclpy.serialization import serialize_message
from swimmer_msgs.msg import Gait, LinkPose, SwimmerState

from swimmer_model.recording.message_schemas import (
    SEPARATOR,
    DefinitionNotFound,
    MessageDefinitions,
    adapted_qos,
    header_stamp_ns,
    offered_qos_yaml,
    parse_offered_qos,
)


def share_text(type_name: str) -> str:
    package, name = type_name.split('/')
    return (Path(get_package_share_directory(package)) / 'msg' / f'{name}.msg').read_text()


def test_swimmer_state_is_its_text_then_each_dependency_depth_first_in_sorted_order():
    definition = MessageDefinitions().get('swimmer_msgs/msg/SwimmerState')
    # Sorted dependencies, each followed by its own (Twist -> Vector3, Header -> Time).
    order = [
        'geometry_msgs/Pose2D',
        'geometry_msgs/Twist',
        'geometry_msgs/Vector3',
        'std_msgs/Header',
        'builtin_interfaces/Time',
        'swimmer_msgs/LinkPose',
    ]
    expected = share_text('swimmer_msgs/SwimmerState') + ''.join(
        f'\n{"=" * 80}\nMSG: {name}\n{share_text(name)}' for name in order
    )
    assert definition.text == expected
    assert definition.type_name == 'swimmer_msgs/msg/SwimmerState'
    assert definition.encoding == 'ros2msg'
    assert definition.text.count('MSG: geometry_msgs/Vector3') == 1  # used twice, once here


def test_the_definition_decodes_a_real_message_with_mcap_ros2_alone():
    definition = MessageDefinitions().get('swimmer_msgs/msg/SwimmerState')
    message = SwimmerState(
        frame_number=12345,
        joint_angles=[0.5, -0.25],
        links=[LinkPose(x=1.5, y=-2.0, yaw=0.125, valid=True)],
    )
    message.header.stamp.sec, message.header.stamp.nanosec = 17, 250
    message.body_velocity.angular.z = 3.5
    decode = generate_dynamic(definition.type_name, definition.text)[definition.type_name]
    decoded = decode(serialize_message(message))
    assert decoded.frame_number == 12345
    assert decoded.joint_angles == [0.5, -0.25]
    assert (decoded.links[0].x, decoded.links[0].yaw, decoded.links[0].valid) == (1.5, 0.125, True)
    assert decoded.body_velocity.angular.z == 3.5
    assert (decoded.header.stamp.sec, decoded.header.stamp.nanosec) == (17, 250)


@pytest.fixture
def share(tmp_path):
    """A fake install: pkg_a/msg/{Top,Inner,Leaf}.msg, with a bare name and a comment trap."""
    msg = tmp_path / 'pkg_a' / 'msg'
    msg.mkdir(parents=True)
    (msg / 'Top.msg').write_text(
        '# Inner and pkg_a/Leaf in a comment are not fields\n'
        'uint8 KIND = 3\n'
        'Inner[] inners   # bare name: same package\n'
        'pkg_a/Leaf[2] leaves\n'
        'string<=8 short\n'
    )
    (msg / 'Inner.msg').write_text('pkg_a/Leaf leaf\nfloat64 x\n')
    (msg / 'Leaf.msg').write_text('int32 value\n')
    return lambda package: tmp_path / package


def test_bare_names_comments_constants_and_repeats(share):
    text = MessageDefinitions(share).get('pkg_a/msg/Top').text
    top, inner, leaf = (share('pkg_a') / 'msg' / f'{n}.msg' for n in ('Top', 'Inner', 'Leaf'))
    assert text == (
        f'{top.read_text()}\n{SEPARATOR}\nMSG: pkg_a/Inner\n{inner.read_text()}'
        f'\n{SEPARATOR}\nMSG: pkg_a/Leaf\n{leaf.read_text()}'
    )


def test_missing_dependency_is_named_and_get_or_empty_gives_an_empty_schema(share):
    (share('pkg_a') / 'msg' / 'Leaf.msg').unlink()
    definitions = MessageDefinitions(share)
    with pytest.raises(DefinitionNotFound, match='pkg_a/Leaf'):
        definitions.get('pkg_a/msg/Top')
    empty = definitions.get_or_empty('pkg_a/msg/Top')
    assert (empty.type_name, empty.encoding, empty.text) == ('pkg_a/msg/Top', '', '')
    with pytest.raises(DefinitionNotFound):
        MessageDefinitions().get('no_such_package/msg/Thing')


def test_header_first_and_the_stamp_read_from_the_cdr_bytes():
    definitions = MessageDefinitions()
    assert definitions.get('swimmer_msgs/msg/SwimmerState').header_first
    assert definitions.get('swimmer_msgs/msg/JointSetpoints').header_first
    assert not definitions.get('swimmer_msgs/msg/LinkPose').header_first
    assert not definitions.get('swimmer_msgs/msg/Gait').header_first  # constants first
    assert not definitions.get_or_empty('no_such_package/msg/Thing').header_first
    message = SwimmerState()
    message.header.stamp.sec, message.header.stamp.nanosec = 1_700_000_123, 987_654_321
    assert header_stamp_ns(serialize_message(message)) == 1_700_000_123_987_654_321
    assert header_stamp_ns(serialize_message(Gait())[:10]) is None  # too short
    message.header.stamp.sec = -5
    assert header_stamp_ns(serialize_message(message)) is None  # before the epoch


def test_offered_qos_round_trip_and_adaptation():
    reliable = {
        'history': 'keep_last',
        'depth': 10,
        'reliability': 'reliable',
        'durability': 'transient_local',
        'deadline': {'sec': 9223372036, 'nsec': 854775807},
    }
    best_effort = dict(reliable, reliability='best_effort', durability='volatile')
    text = offered_qos_yaml([reliable, best_effort])
    assert text.index('history') < text.index('reliability') < text.index('deadline')
    assert parse_offered_qos(text) == [reliable, best_effort]
    assert parse_offered_qos('') == [] and parse_offered_qos(': not [yaml') == []
    assert adapted_qos([reliable]) == ('reliable', 'transient_local')
    assert adapted_qos([reliable, best_effort]) == ('best_effort', 'volatile')
    assert adapted_qos([]) == ('reliable', 'volatile')
