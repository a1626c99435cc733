"""mocap_bridge as a process: NatNet over loopback UDP, and PoseStamped topics, to SwimmerState.

The NatNet server streams a prescribed motion (base link pose and a 3-link gait through the
library's kinematics) as the simulated Motive fits it from markers with 1 mm noise, with
frames dropped and links occluded on a fixed pattern, and a rigid body of no link.
"""

import math
import os
import signal
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.time import Time
from ros_probe import ros_args, wait_until
from sensor_msgs.msg import JointState
from swimmer_msgs.msg import SwimmerState

from swimmer_driver.mocap.planar import yaw_quaternion
from swimmer_driver.natnet.model_def import RigidBodyDescription
from swimmer_driver.natnet.server import NatNetServer, ServerConfig
from swimmer_driver.sim.markers import MocapBody, MotiveSettings, MotiveView
from swimmer_model.config.robot import load_robot
from swimmer_model.gaits.families import ThreeLinkHarmonic
from swimmer_model.physics import se2
from swimmer_model.physics.kinematics import link_poses
from swimmer_model.physics.se2 import wrap
from swimmer_model.ros.qos import DATA_QOS

pytestmark = pytest.mark.ros

ROBOT = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config' / 'robot_3link.yaml'
RATE = 100.0  # [Hz]
WINDOW = 25  # [frames]
MARKER_NOISE = 0.001  # [m]
FRAMES = 400  # streamed to the bridge before the server stops
TIMEOUT = 30.0  # [s] for the bridge to connect and stream on a loaded 2-core machine
BODIES = (MocapBody(0, 'link_1', 11), MocapBody(1, 'link_2', 12), MocapBody(2, 'link_3', 13))
STRAY = RigidBodyDescription('wand', 99)  # streamed, but no link's
DROPPED_PER_100 = (37, 38, 39, 71)
OCCLUDED_PER_100 = {2: range(50, 56), 1: range(90, 91)}  # link -> frame numbers mod 100
TURN_RATE = 2.0  # [rad/s]


def occluded(frame: int) -> set[int]:
    """The links untracked in a frame."""
    return {link for link, frames in OCCLUDED_PER_100.items() if frame % 100 in frames}


def base_pose(t: float) -> np.ndarray:
    """The prescribed base-link pose [m, m, rad]: drifting, turning more than a whole turn in
    the seconds a test listens."""
    return np.array([2.0 + 0.05 * t, 0.75 + 0.03 * math.sin(2.0 * t), 2.9 + TURN_RATE * t])


def base_velocity(t: float) -> np.ndarray:
    """d/dt of base_pose in the body frame (u, w, omega)."""
    beta = base_pose(t)[2]
    vx, vy = 0.05, 0.06 * math.cos(2.0 * t)
    return np.array(
        [
            math.cos(beta) * vx + math.sin(beta) * vy,
            -math.sin(beta) * vx + math.cos(beta) * vy,
            TURN_RATE,
        ]
    )


class PrescribedMotion:
    """The NatNet server's pose source; keeps each frame's truth (time, link poses, theta)."""

    def __init__(self) -> None:
        self.robot = load_robot(ROBOT)
        self.gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi * 0.5)
        self.view = MotiveView(self.robot.swimmer, BODIES, RATE, MotiveSettings(MARKER_NOISE))
        self.truth: dict[int, tuple[float, np.ndarray, np.ndarray]] = {}

    def __call__(self, frame: int, t: float):
        theta = self.gait.theta(t)
        links = se2.compose(base_pose(t), link_poses(self.robot.swimmer, theta))
        self.truth[frame] = (t, links, theta)
        bodies = [
            replace(b, tracking_valid=False) if k in occluded(frame) else b
            for k, b in enumerate(self.view.observe(links))
        ]
        return (*bodies, replace(bodies[0], id=STRAY.id))


@pytest.fixture
def bridge():
    """Start mocap_bridge processes with parameters; SIGINT (then kill) at teardown."""
    procs = []

    def start(**params) -> subprocess.Popen:
        args = [a for key, value in params.items() for a in ('-p', f'{key}:={value}')]
        proc = subprocess.Popen(
            [
                sys.executable,
                '-m',
                'swimmer_driver.nodes.mocap_bridge',
                *ros_args(),
                *args,
            ],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
            try:
                proc.communicate(timeout=10)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.communicate()


def stop(proc: subprocess.Popen) -> tuple[str, str]:
    """SIGINT the bridge; its stdout and stderr once it has exited 0."""
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=10)
    assert proc.returncode == 0 and 'Traceback' not in err, err
    return out, err


def rms(errors) -> float:
    return float(np.sqrt(np.mean(np.square(errors))))


def windowed_mean(values: dict[int, np.ndarray], frame: int) -> np.ndarray:
    """The bridge's causal moving average of truth: the frames in the last WINDOW that it got."""
    return np.mean([values[f] for f in range(frame - WINDOW + 1, frame + 1) if f in values], axis=0)


def test_natnet_stream_becomes_the_swimmer_state(ros_probe, bridge, tmp_path):
    motion = PrescribedMotion()
    dropped = frozenset(n for n in range(100_000) if n % 100 in DROPPED_PER_100)
    server = NatNetServer(
        (*motion.view.descriptions(), STRAY),
        motion,
        ServerConfig(rate_hz=RATE, command_port=0, multicast=False, dropped_frames=dropped),
    )
    mocap = tmp_path / 'mocap.yaml'  # by name, by id, and by name with a stale id
    mocap.write_text(
        yaml.safe_dump(
            {
                'mocap': {
                    'up_axis': 'y',
                    'rigid_bodies': [
                        {'link': 0, 'name': 'link_1'},
                        {'link': 1, 'id': 12},
                        {'link': 2, 'name': 'link_3', 'id': 7},
                    ],
                }
            }
        )
    )
    states = ros_probe.collect(SwimmerState, '/swimmer/state', DATA_QOS, stamped=True)
    joints = ros_probe.collect(JointState, '/swimmer/joint_states', DATA_QOS, stamped=True)
    tail = ros_probe.collect(PoseStamped, '/swimmer/links/link_3', DATA_QOS, stamped=True)
    diagnostics = ros_probe.collect(DiagnosticArray, '/diagnostics', 10, stamped=True)
    with server:
        proc = bridge(
            robot_config=ROBOT,
            mocap_config=mocap,
            server_address='127.0.0.1',
            command_port=server.command_port,
            smoothing_window=WINDOW,
            diagnostics_period=0.5,
        )
        wait_until(lambda: len(states) >= FRAMES, f'{FRAMES} states', TIMEOUT)
    count = len(diagnostics)
    # A whole period with the server gone.
    wait_until(lambda: len(diagnostics) >= count + 2, 'two more diagnostics', TIMEOUT)
    out, err = stop(proc)

    by_frame = {msg.frame_number: msg for _, msg in states}
    frames = sorted(by_frame)
    first, last = frames[0], frames[-1]
    # Every frame sent arrives once, in order; those never sent (dropped, or skipped by a
    # server that fell behind) are counted, not invented.
    sent = {f for f in motion.truth if first <= f <= last}
    assert [msg.frame_number for _, msg in states] == frames
    assert set(frames) == sent and not sent & dropped
    published = int(out.split('published ')[1].split()[0])
    assert out.strip().endswith('messages on /swimmer/state') and published >= len(states)
    # The bridge got frames before this subscriber matched its publisher (the data QoS is
    # volatile): one state per frame, the tail of what the server sent. Its counts and its
    # windows run over those.
    got = sorted(motion.truth)[-published:]
    assert got[-1] == last
    received = frozenset(got)
    status = diagnostics[-1][1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert status.level == b'\x02' and status.message == 'no mocap frames'
    assert int(values['dropped frames total']) == got[-1] - got[0] + 1 - published > 0
    assert values['unknown rigid bodies'] == '99'
    assert "link 2 (rigid body 'link_3' id 7): the server streams it as id 13" in err
    assert 'rigid body id 99 is no link of the mocap mapping: ignored' in err
    assert any(
        'link_3 (' in {kv.key: kv.value for kv in d.status[0].values}['untracked links']
        for _, d in diagnostics
    )

    # Tracking loss: flagged and NaN, never published as valid; valid also needs the rates,
    # two samples of each link in the window.
    def has_rates(frame: int) -> bool:
        window = [g for g in range(frame - WINDOW + 1, frame + 1) if g in received]
        return all(sum(k not in occluded(g) for g in window) >= 2 for k in range(3))

    for frame in frames:
        msg, lost = by_frame[frame], occluded(frame)
        assert msg.valid == (not lost and has_rates(frame)), frame
        assert [link.valid for link in msg.links] == [k not in lost for k in range(3)]
        assert [link.valid for link in msg.links_raw] == [k not in lost for k in range(3)]
        for k in lost:
            assert math.isnan(msg.links[k].x) and math.isnan(msg.links_raw[k].yaw)
        assert math.isnan(msg.body_pose.x) == (1 in lost)
        assert math.isnan(msg.joint_angles[1]) == bool(lost)

    # Accuracy: raw against truth, smoothed against the same smoothing of truth.
    truth_links = {f: motion.truth[f][1] for f in got}
    truth_theta = {f: motion.truth[f][2] for f in got}
    tracked = {k: {f: truth_links[f][k] for f in got if k not in occluded(f)} for k in range(3)}
    joint_tracked = [
        {f: truth_theta[f][j] for f in got if not occluded(f) & {j, j + 1}} for j in range(2)
    ]
    good = [f for f in frames if by_frame[f].valid]
    assert len(good) > FRAMES * 0.8
    raw = np.array([[(p.x, p.y, p.yaw) for p in by_frame[f].links_raw] for f in good])
    true = np.array([truth_links[f] for f in good])
    assert rms(raw[:, 1, :2] - true[:, 1, :2]) < 0.002  # body position [m]
    assert rms(wrap(raw[:, :, 2] - true[:, :, 2])) < 0.01  # link yaws [rad]
    smoothed_theta = np.array([by_frame[f].joint_angles for f in good])
    expected_theta = [[windowed_mean(joint_tracked[j], f) for j in range(2)] for f in good]
    assert rms(smoothed_theta - expected_theta) < 0.01
    smoothed_body = np.array(
        [
            [by_frame[f].body_pose.x, by_frame[f].body_pose.y, by_frame[f].body_pose.theta]
            for f in good
        ]
    )
    expected_body = np.array([windowed_mean(tracked[1], f) for f in good])
    assert rms(smoothed_body[:, :2] - expected_body[:, :2]) < 0.002
    assert rms(wrap(smoothed_body[:, 2] - expected_body[:, 2])) < 0.01
    # The heading turned through +-pi and went on, continuous, for the whole turn.
    assert np.any(np.abs(np.diff(wrap(true[:, 1, 2]))) > math.pi)
    assert np.all(np.abs(np.diff(smoothed_body[:, 2])) < 0.5)  # a jump would be 2*pi
    turned = expected_body[-1, 2] - expected_body[0, 2]
    assert turned > 2 * math.pi
    assert smoothed_body[-1, 2] - smoothed_body[0, 2] == pytest.approx(turned, abs=0.02)
    # Rates: the least-squares slope over the window, at the window's centre time (where the
    # window is nearly full: a slope over a few noisy samples is as noisy as they are).
    windows = {f: [g for g in range(f - WINDOW + 1, f + 1) if g in tracked[1]] for f in good}
    full = [f for f in good if len(windows[f]) >= WINDOW - 5]
    centres = [np.mean([motion.truth[g][0] for g in windows[f]]) for f in full]
    velocity = np.array(
        [
            [
                by_frame[f].body_velocity.linear.x,
                by_frame[f].body_velocity.linear.y,
                by_frame[f].body_velocity.angular.z,
            ]
            for f in full
        ]
    )
    expected_velocity = np.array([base_velocity(t) for t in centres])
    assert rms(velocity[:, :2] - expected_velocity[:, :2]) < 0.005  # [m/s]
    assert rms(velocity[:, 2] - expected_velocity[:, 2]) < 0.05  # [rad/s]

    # Stamps: receipt time on the node clock, always increasing; latency: Motive's, from the
    # tick stamps.
    assert np.all(np.diff([Time.from_msg(msg.header.stamp).nanoseconds for _, msg in states]) > 0)
    ages = [
        (received - Time.from_msg(msg.header.stamp).nanoseconds) * 1e-9
        for received, msg in states[-100:]
    ]
    assert min(ages) > 0.0 and np.median(ages) < 0.05  # not Motive time, nor a clock offset
    latencies = np.array([msg.latency for _, msg in states])  # the server thread's lateness
    assert latencies.min() > 0.0 and np.median(latencies) < 0.01
    assert {msg.header.frame_id for _, msg in states} == {'pool'}

    # The same frames on the standard topics: tracked joints and tracked links only.
    by_stamp = {(m.header.stamp.sec, m.header.stamp.nanosec): m for _, m in states}
    assert len(joints) == sum(has_rates(f) and 1 not in occluded(f) for f in frames)
    for _, msg in joints:
        state = by_stamp[(msg.header.stamp.sec, msg.header.stamp.nanosec)]
        assert msg.name == ['joint_1', 'joint_2'][: len(msg.name)]
        assert msg.position.tolist() == list(state.joint_angles)[: len(msg.name)]
        assert len(msg.name) == (1 if 2 in occluded(state.frame_number) else 2)
    assert len(tail) == sum(2 not in occluded(f) for f in frames)
    for _, msg in tail:
        state = by_stamp[(msg.header.stamp.sec, msg.header.stamp.nanosec)]
        yaw = 2.0 * math.atan2(msg.pose.orientation.z, msg.pose.orientation.w)
        assert wrap(yaw - state.links[2].yaw) == pytest.approx(0.0, abs=1e-9)
        assert (msg.pose.position.x, msg.header.frame_id) == (state.links[2].x, 'pool')


def test_pose_topics_input(ros_probe, bridge):
    robot = load_robot(ROBOT)
    gait = ThreeLinkHarmonic(0.78, 0.25, omega=2 * math.pi)
    prefix = f'/mocap_test_{os.getpid()}'
    pubs = [
        ros_probe.node.create_publisher(PoseStamped, f'{prefix}/{name}/pose', 10)
        for name in robot.link_names
    ]
    states = ros_probe.collect(SwimmerState, '/swimmer/state', DATA_QOS, stamped=True)
    proc = bridge(
        robot_config=ROBOT,
        mocap_config=ROBOT.with_name('mocap_3link.yaml'),
        input='pose_topics',
        pose_topic_pattern=f'{prefix}/{{name}}/pose',
        smoothing_window=1,
        sync_timeout=0.03,
    )
    wait_until(
        lambda: all(pub.get_subscription_count() == 1 for pub in pubs),
        "the bridge's pose subscriptions",
        TIMEOUT,
    )
    start_ns = ros_probe.node.get_clock().now().nanoseconds
    truth = {}
    for n in range(200):
        stamp_ns = start_ns + n * 10_000_000
        links = se2.compose(base_pose(n / RATE), link_poses(robot.swimmer, gait.theta(n / RATE)))
        truth[stamp_ns] = (n, links)
        for k in (2, 0, 1) if n % 2 else (0, 1, 2):
            if k == 2 and n % 50 in (20, 21, 22):
                continue  # this link's driver missed the frame
            msg = PoseStamped()
            msg.header.stamp = Time(nanoseconds=stamp_ns).to_msg()
            msg.pose.position.x, msg.pose.position.y, msg.pose.position.z = *links[k, :2], 0.02
            o = msg.pose.orientation
            o.x, o.y, o.z, o.w = yaw_quaternion(links[k, 2])
            pubs[k].publish(msg)
        time.sleep(0.01)
    wait_until(lambda: len(states) >= 150 and states[-1][1].frame_number >= 190, 'the states', 10.0)
    stop(proc)

    # Best effort may lose a pose on a loaded machine: what is valid must be exact, what the
    # driver missed must be invalid, and nearly everything else valid.
    tracked = missed_frames = 0
    for _, msg in states:
        n, links = truth[Time.from_msg(msg.header.stamp).nanoseconds]
        missed = n % 50 in (20, 21, 22)
        missed_frames += missed
        assert not (missed and msg.links_raw[2].valid)
        for k, pose in enumerate(msg.links_raw):
            if pose.valid:
                tracked += 1
                assert (pose.x, pose.y) == pytest.approx(tuple(links[k, :2]), abs=1e-9)
                assert wrap(pose.yaw - links[k, 2]) == pytest.approx(0.0, abs=1e-9)
        if msg.links_raw[1].valid and msg.links_raw[2].valid:
            assert msg.joint_angles[1] == pytest.approx(gait.theta(n / RATE)[1], abs=1e-9)
    assert tracked > 0.95 * (3 * len(states) - missed_frames)


@pytest.mark.parametrize(
    'mocap, params, message',
    [
        (
            {'rigid_bodies': [{'link': 0, 'id': 1}, {'link': 1, 'id': 2}]},
            {},
            r'no rigid body for link(s) [2] of the 3-link robot',
        ),
        (
            {'rigid_bodies': [{'link': 0, 'id': 1}, {'link': 1, 'id': 2}, {'link': 2, 'id': 3}]},
            {'input': 'pose_topics'},
            'rigid bodies need names here: link 0 (rigid body id 1)',
        ),
        (
            {'rigid_bodies': [{'link': k, 'id': k} for k in range(3)]},
            {'input': 'vrpn'},
            "input 'vrpn' is not one of natnet, pose_topics",
        ),
        (
            {'rigid_bodies': [{'link': k, 'id': k} for k in range(3)]},
            {'smoothing_window': 0},
            'Parameter smoothing_window out of range. Min: 1, Max: 1000',
        ),
    ],
)
def test_bad_configuration_is_one_line_and_exit_1(bridge, tmp_path, mocap, params, message):
    path = tmp_path / 'mocap.yaml'
    path.write_text(yaml.safe_dump({'mocap': mocap}))
    proc = bridge(robot_config=ROBOT, mocap_config=path, **params)
    out, err = proc.communicate(timeout=TIMEOUT)
    assert proc.returncode == 1
    assert err.strip().splitlines()[-1].startswith('mocap_bridge: ') and message in err
    assert 'Traceback' not in err + out
