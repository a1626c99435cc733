"""The mocap bridge's core (mocap.bridge, mocap.pose_topics): what it publishes of a tracked
state, its counts and health on a fake clock, and the pose-topics input without ROS."""

import math
from pathlib import Path

import numpy as np
import pytest

from swimmer_driver.mocap.bridge import (
    BridgeCore,
    LinkReading,
    joint_reading,
    link_poses_out,
    link_readings,
    natnet_config,
)
from swimmer_driver.mocap.diagnostics import ERROR, OK, InputCounters
from swimmer_driver.mocap.planar import PlanarPose, yaw_quaternion
from swimmer_driver.mocap.pose_sync import PoseFrameAssembler
from swimmer_driver.mocap.pose_topics import PoseTopics, topic_names
from swimmer_driver.mocap.tracker import MocapSample, SwimmerTracker
from swimmer_model.config.robot import load_robot
from swimmer_model.physics import se2
from swimmer_model.physics.kinematics import link_poses

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
ROBOT = load_robot(CONFIG / 'robot_3link.yaml')
JOINTS = ('joint_1', 'joint_2')


# The robot's links at yaws 0, 0.2 and 0.4 rad where its geometry puts them, for the core
# (which checks the links' joints against the robot's).
CHAIN = tuple(
    PlanarPose(*pose)
    for pose in se2.compose(np.array([0.35, 0.1, 0.2]), link_poses(ROBOT.swimmer, [0.2, 0.2]))
)


def sample(frame: int, links=None) -> MocapSample:
    links = links or tuple(PlanarPose(0.3 * k, 0.1, 0.2 * k) for k in range(3))
    return MocapSample(frame, frame / 100, links, 0.004, (0.001, 0.002, math.nan))


def tracked(*samples: MocapSample):
    tracker = SwimmerTracker(3, 0, window=1)
    return [tracker.update(s) for s in samples][-1]


class FakeClocks:
    """The node clock [ns] and the diagnostics interval's [s], moved by hand."""

    def __init__(self) -> None:
        self.ns = 5_000_000_000
        self.s = 10.0

    def now_ns(self) -> int:
        return self.ns

    def now_s(self) -> float:
        return self.s


def test_link_readings_carry_each_link_with_its_flags_and_marker_error():
    untracked = sample(2, (PlanarPose(0.0, 0.1, 0.0), None, PlanarPose(0.6, 0.1, 0.4)))
    state = tracked(sample(1), untracked)
    readings = link_readings(state, state.links)
    assert readings[0] == LinkReading(0.0, 0.1, 0.0, True, True, 0.001)
    assert not readings[1].valid and not readings[1].tracked and math.isnan(readings[1].x)
    assert readings[2].valid and math.isnan(readings[2].mean_error)  # not reported
    raw = link_readings(state, state.links_raw)
    assert [r.valid for r in raw] == [True, False, True]


def test_joint_states_name_only_the_tracked_joints():
    state = tracked(sample(1), sample(2))
    reading = joint_reading(state, JOINTS)
    assert reading.names == list(JOINTS)
    assert reading.positions == pytest.approx([0.2, 0.2])
    assert reading.velocities == pytest.approx([0.0, 0.0])
    one = tracked(
        sample(1), sample(2, (PlanarPose(0.0, 0.1, 0.0), PlanarPose(0.3, 0.1, 0.2), None))
    )
    assert joint_reading(one, JOINTS).names == ['joint_1']
    none = tracked(sample(1, (None, PlanarPose(0.3, 0.1, 0.2), None)))
    assert joint_reading(none, JOINTS) is None


def test_link_poses_go_out_for_valid_links_only_as_yaw_quaternions():
    untracked = sample(2, (PlanarPose(0.0, 0.1, 0.0), None, PlanarPose(0.6, 0.1, 0.4)))
    out = link_poses_out(tracked(sample(1), untracked))
    assert [(p.link, p.x, p.y) for p in out] == [(0, 0.0, 0.1), (2, pytest.approx(0.6), 0.1)]
    np.testing.assert_allclose(out[0].quaternion, yaw_quaternion(0.0))
    np.testing.assert_allclose(out[1].quaternion, yaw_quaternion(0.4))


def test_a_sample_is_published_counted_and_aged_on_the_node_clock():
    clocks, published = FakeClocks(), []
    core = BridgeCore(ROBOT, 1, 20.0, clocks.now_ns, clocks.now_s)
    stamp_ns = clocks.ns - 3_000_000  # published 3 ms after its stamp
    assert core.handle(sample(1, CHAIN), stamp_ns, published.append) is None
    assert core.published == 1 and core.unhandled == 0 and published[0].frame_number == 1
    clocks.s += 0.5
    report = dict(core.report({'input': 'natnet'}, InputCounters()).values)
    assert report['age at publish p50 [ms]'] == '3.000'
    assert report['states'] == '1' and report['rate [Hz]'] == '2.0'
    assert report['unhandled samples'] == '0' and report['input'] == 'natnet'


def test_a_sample_that_fails_is_counted_described_and_not_raised():
    clocks = FakeClocks()
    core = BridgeCore(ROBOT, 1, 20.0, clocks.now_ns, clocks.now_s)

    def broken(state) -> None:
        raise RuntimeError('publisher gone')

    assert core.handle(sample(7, CHAIN), 0, broken) == (
        'frame 7 not handled: RuntimeError: publisher gone'
    )
    short = MocapSample(8, 0.08, (None, None))
    assert core.handle(short, 0, lambda state: None) == (
        'frame 8 not handled: ValueError: 2 link poses for 3 links'
    )
    assert core.published == 0 and core.unhandled == 2
    clocks.s += 1.0
    report = core.report({}, InputCounters())
    assert report.level == ERROR and report.message == 'no mocap frames'
    assert dict(report.values)['unhandled samples'] == '2'
    assert core.handle(sample(8, CHAIN), 0, lambda state: None) is None  # 7 was tracked
    assert core.report({}, InputCounters()).level == OK


def test_the_natnet_client_is_configured_from_the_parameters():
    values = {
        'server_address': '10.0.0.2',
        'command_port': 1510,
        'data_port': 1511,
        'multicast_address': '',
        'local_address': '0.0.0.0',
    }
    unicast = natnet_config(values)
    assert unicast.server_address == '10.0.0.2' and not unicast.multicast
    multicast = natnet_config({**values, 'multicast_address': '239.255.42.99'})
    assert multicast.multicast and multicast.multicast_group == '239.255.42.99'
    assert unicast.multicast_group == type(unicast).multicast_group


def test_pose_topics_are_named_by_the_pattern_and_only_name_is_substituted():
    assert topic_names('/vrpn/{name}/pose', ('a', 'b')) == ('/vrpn/a/pose', '/vrpn/b/pose')
    for bad in ('/vrpn/{id}/pose', '/vrpn/{0}/pose', '/vrpn/{name/pose'):
        with pytest.raises(ValueError, match='only {name} may be substituted'):
            topic_names(bad, ('a',))


def test_pose_topics_hand_over_frames_and_count_unusable_poses():
    frames = []
    topics = ('/a', '/b', '/c')
    core = PoseTopics(
        topics, PoseFrameAssembler(3, 0.002, 0.05), lambda s, ns: frames.append((s, ns))
    )
    level = (0.0, 0.0, 0.0, 1.0)
    for link in range(3):
        core.add(link, 1_000_000_000, (0.5 * link, 0.2, 0.0), level)
    assert len(frames) == 1
    assert frames[0][1] == 1_000_000_000 and frames[0][0].links[2] == PlanarPose(1.0, 0.2, 0.0)
    core.add(0, 1_010_000_000, (math.nan, 0.2, 0.0), level)
    status = core.status()
    assert status['input'] == 'pose_topics' and status['topics'] == '/a /b /c'
    assert status['unusable poses'] == '1' and core.counters() == InputCounters(rejected=1)
    assert set(status) == {'input', 'topics', 'incomplete frames', 'late poses', 'unusable poses'}
