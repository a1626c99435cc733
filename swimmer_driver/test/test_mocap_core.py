"""The mocap bridge's pure core: frames, mapping, unwrapping, smoothing, tracking, sync."""

import logging
import math
import os
import sys
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from swimmer_driver.mocap.diagnostics import ERROR, OK, WARN, BridgeHealth, InputCounters
from swimmer_driver.mocap.frame_check import (
    OUT_OF_SEQUENCE,
    RESTART_FRAMES,
    TIMESTAMP_NOT_FINITE,
    FrameCheck,
)
from swimmer_driver.mocap.mapping import load_mocap, mapping_from_dict
from swimmer_driver.mocap.natnet_input import (
    STALE_FRAMES,
    FrameClock,
    FrameConverter,
    NatNetInput,
)
from swimmer_driver.mocap.planar import PlanarPose, planar_pose, unwrap, yaw_quaternion
from swimmer_driver.mocap.pose_sync import PoseFrameAssembler
from swimmer_driver.mocap.smoothing import FrameWindow
from swimmer_driver.mocap.tracker import MocapSample, SwimmerTracker, TrackerStats
from swimmer_driver.natnet.client import ClientConfig
from swimmer_driver.natnet.frame import Frame, RigidBody
from swimmer_driver.natnet.model_def import ModelDefinitions, RigidBodyDescription
from swimmer_model.config.schema import ConfigError
from swimmer_model.physics import se2
from swimmer_model.physics.geometry import Swimmer
from swimmer_model.physics.kinematics import link_poses
from swimmer_model.physics.se2 import wrap

CONFIG = Path(__file__).resolve().parents[2] / 'swimmer_bringup' / 'config'
# Motive axes of pool vectors for Motive's default Y-up: pool (x, y, z) -> Motive (x, z, -y).
POOL_TO_MOTIVE = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]])


def motive_quaternion(pool_rotation: Rotation) -> tuple[float, ...]:
    """(qx, qy, qz, qw) in Motive's Y-up axes of a rotation given in pool axes."""
    matrix = POOL_TO_MOTIVE @ pool_rotation.as_matrix() @ POOL_TO_MOTIVE.T
    return tuple(Rotation.from_matrix(matrix).as_quat())


# ---- Y-up to z-up, plane projection, yaw ----------------------------------------------------


@pytest.mark.parametrize('beta', [0.0, 0.4, -1.3, 3.1, -3.1, math.pi / 2])
def test_rotation_about_motive_y_is_pool_yaw(beta):
    quaternion = (0.0, math.sin(beta / 2), 0.0, math.cos(beta / 2))
    pose = planar_pose((1.5, 0.02, -0.7), quaternion, 'y')
    assert pose.x == pytest.approx(1.5) and pose.y == pytest.approx(0.7)
    assert wrap(pose.yaw - beta) == pytest.approx(0.0, abs=1e-12)


def test_yaw_is_the_heading_of_a_tilted_link():
    # Heading 0.8 rad, then pitched 0.3 rad and rolled 0.2 rad about the link's own axes:
    # the major axis still points along 0.8 rad in the plane.
    rotation = Rotation.from_euler('ZYX', [0.8, 0.3, 0.2])
    assert planar_pose((0, 0, 0), motive_quaternion(rotation), 'y').yaw == pytest.approx(0.8)
    # Motive's z is the pool's -y: a rotation about it only tilts the link.
    tilt = (0.0, 0.0, math.sin(0.15), math.cos(0.15))
    assert planar_pose((0, 0, 0), tilt, 'y').yaw == pytest.approx(0.0, abs=1e-12)


def test_z_up_is_the_pool_frame_and_scale_does_not_matter():
    quaternion = tuple(2.0 * q for q in (0.0, 0.0, math.sin(-1.1), math.cos(-1.1)))
    assert planar_pose((0.3, -0.4, 0.05), quaternion, 'z') == pytest.approx(
        PlanarPose(0.3, -0.4, -2.2)
    )
    assert planar_pose((0.3, -0.4, 0.05), yaw_quaternion(2.5), 'z').yaw == pytest.approx(2.5)


def test_poses_without_numbers_are_refused():
    assert planar_pose((0, 0, 0), (0, 0, 0, 0), 'y') is None
    assert planar_pose((math.nan, 0, 0), (0, 0, 0, 1), 'y') is None
    assert planar_pose((0, 0, 0), (math.nan, 0, 0, 1), 'z') is None
    with pytest.raises(ValueError, match='up axis'):
        planar_pose((0, 0, 0), (0, 0, 0, 1), 'x')


def test_wrap_and_unwrap_across_pi():
    assert wrap(math.pi) == pytest.approx(-math.pi)
    assert wrap(1.5 * math.pi) == pytest.approx(-0.5 * math.pi)
    assert wrap(-7.0) == pytest.approx(-7.0 + 2 * math.pi)
    assert unwrap(3.1, -3.1) == pytest.approx(2 * math.pi - 3.1)
    assert unwrap(-3.1, 3.1) == pytest.approx(3.1 - 2 * math.pi)
    assert unwrap(20.0, wrap(20.1)) == pytest.approx(20.1)


# ---- mapping by name and id, config errors --------------------------------------------------


def test_prototype_mappings_load():
    for n_links in (3, 5):
        mapping = load_mocap(CONFIG / f'mocap_{n_links}link.yaml', n_links)
        assert mapping.up_axis == 'y'
        assert mapping.resolve(None).link_of_id == {k + 1: k for k in range(n_links)}
        assert mapping.names() == tuple(f'link_{k + 1}' for k in range(n_links))


def mapping_of(*entries, up_axis='y', n_links=3):
    return mapping_from_dict(
        {'mocap': {'up_axis': up_axis, 'rigid_bodies': list(entries)}}, n_links
    )


def test_names_resolve_through_the_servers_definitions():
    mapping = mapping_of(
        {'link': 2, 'name': 'tail'}, {'link': 0, 'name': 'head'}, {'link': 1, 'id': 12}
    )
    assert mapping.resolve(None).link_of_id == {12: 1}  # names wait for the definitions
    resolution = mapping.resolve({'head': 31, 'tail': 33, 'wand': 40})
    assert resolution.link_of_id == {31: 0, 12: 1, 33: 2}
    assert resolution.warnings == ()


def test_a_name_wins_over_a_stale_id_and_missing_names_fall_back_or_untrack():
    mapping = mapping_of(
        {'link': 0, 'name': 'head', 'id': 1},
        {'link': 1, 'name': 'mid', 'id': 2},
        {'link': 2, 'name': 'tail'},
    )
    resolution = mapping.resolve({'head': 7})
    assert resolution.link_of_id == {7: 0, 2: 1}
    assert len(resolution.warnings) == 3
    assert "'head'" in resolution.warnings[0] and 'id 7, not 1' in resolution.warnings[0]
    assert 'using id 2' in resolution.warnings[1]
    assert 'untracked' in resolution.warnings[2] and 'link 2' in resolution.warnings[2]


@pytest.mark.parametrize(
    'entries, message',
    [
        ([{'link': 0, 'id': 1}, {'link': 1, 'id': 2}], r'no rigid body for link\(s\) \[2\]'),
        (
            [{'link': 0, 'id': 1}, {'link': 0, 'id': 2}, {'link': 2, 'id': 3}],
            'link 0 appears twice',
        ),
        ([{'link': 0, 'id': 1}, {'link': 1, 'id': 1}, {'link': 2, 'id': 3}], 'id 1 appears twice'),
        ([{'link': 0, 'name': 'a'}, {'link': 1, 'name': 'a'}, {'link': 2, 'id': 3}], "'a' appears"),
        ([{'link': 3, 'id': 1}], r'rigid_bodies\[0\]\.link: 3 is not a link .*; allowed: 0..2'),
        ([{'link': 0}], r'rigid_bodies\[0\]\.name: neither a name nor an id'),
        ([{'link': 0, 'id': '1'}], r"rigid_bodies\[0\]\.id: '1' is not an integer"),
        (['link_1'], r"rigid_bodies\[0\]: 'link_1' is not a mapping"),
    ],
)
def test_bad_mappings_are_refused_with_the_entry(entries, message):
    with pytest.raises(ConfigError, match=message):
        mapping_of(*entries)


def test_bad_files_are_refused_with_the_file(tmp_path):
    with pytest.raises(ConfigError, match="mocap.up_axis: 'x' is not one of the choices"):
        mapping_of({'link': 0, 'id': 1}, up_axis='x', n_links=1)
    path = tmp_path / 'mocap.yaml'
    path.write_text('mocap: [1, 2')
    with pytest.raises(ConfigError, match=f'{path}:1: not valid YAML'):
        load_mocap(path, 3)
    with pytest.raises(ConfigError, match='cannot read'):
        load_mocap(tmp_path / 'absent.yaml', 3)
    with pytest.raises(ValueError, match=r'need names here: link 1 \(rigid body id 2\)'):
        mapping_of({'link': 0, 'name': 'a'}, {'link': 1, 'id': 2}, n_links=2).names()


# ---- NatNet frames to samples: unknown rigid bodies, tracking flags, latency ---------------


def body(body_id, beta=0.0, x=0.0, valid=True):
    return RigidBody(
        body_id, (x, 0.0, 0.0), (0.0, math.sin(beta / 2), 0.0, math.cos(beta / 2)), 0.0, valid
    )


def test_frames_map_by_name_unknown_bodies_are_reported_once(caplog):
    mapping = mapping_of(
        {'link': 0, 'name': 'head'}, {'link': 1, 'id': 2}, {'link': 2, 'name': 'tail'}
    )
    converter = FrameConverter(mapping, 3)
    frame = Frame(
        5,
        rigid_bodies=(body(11, 0.5, x=1.0), body(2, 0.2), body(13, valid=False), body(99)),
        timestamp=0.05,
    )
    assert converter.convert(frame) is None  # names need the server's definitions
    assert converter.early == 1
    converter.set_definitions(
        ModelDefinitions(
            (
                RigidBodyDescription('head', 11),
                RigidBodyDescription('tail', 13),
                RigidBodyDescription('wand', 99),
            )
        )
    )
    with caplog.at_level(logging.WARNING):
        for frame_number in (6, 7):
            sample = converter.convert(
                Frame(frame_number, rigid_bodies=frame.rigid_bodies, timestamp=0.01 * frame_number)
            )
    assert sample.frame_number == 7 and sample.time == pytest.approx(0.07)
    assert sample.links[0] == pytest.approx(PlanarPose(1.0, 0.0, 0.5))
    assert sample.links[2] is None  # tracking_valid false
    assert converter.unknown_ids == {99} and converter.early == 1
    assert sample.links[1] == pytest.approx(PlanarPose(0.0, 0.0, 0.2))  # by id
    assert [r.message for r in caplog.records if 'no link' in r.message] == [
        'rigid body id 99 is no link of the mocap mapping: ignored'
    ]
    # Motive re-created 'head' under a new id: the mapping follows the new definitions.
    converter.set_definitions(
        ModelDefinitions((RigidBodyDescription('head', 21), RigidBodyDescription('tail', 13)))
    )
    sample = converter.convert(Frame(8, rigid_bodies=(body(21, -0.4), body(11, 0.5))))
    assert sample.links[0].yaw == pytest.approx(-0.4) and converter.unknown_ids == {11}


def test_stale_or_inconsistent_model_definitions_are_an_error_and_asked_for_again():
    mapping = mapping_of(
        {'link': 0, 'name': 'head'}, {'link': 1, 'name': 'mid'}, {'link': 2, 'name': 'tail'}
    )
    natnet = NatNetInput(ClientConfig(), FrameConverter(mapping, 3), lambda s, n: None, int)
    refreshed = []
    natnet.client.refresh_definitions = refreshed.append
    health = BridgeHealth(('head', 'mid', 'tail'))
    bodies = (body(1), body(2), body(3))

    def feed(definitions, frames, bodies=bodies):
        for n in frames:
            natnet.handle([Frame(n, rigid_bodies=bodies, timestamp=n / 100)], n, definitions, 0)
        counters = replace(natnet.counters(), receiving=True)  # no thread started here
        return health.report(TrackerStats(), natnet.status(), counters)

    names = ('head', 'mid', 'tail')
    good = ModelDefinitions(tuple(RigidBodyDescription(n, i + 1) for i, n in enumerate(names)))
    assert feed(good, range(3)).message == 'no mocap frames'  # (no states recorded here)
    assert natnet.counters().definitions_problem == ''
    # A set that lacks a name of the mapping: its link can never be tracked.
    partial = ModelDefinitions(good.descriptions[:2])
    report = feed(partial, range(3, 5))
    assert report.level == ERROR
    assert report.message == 'model definitions define no rigid body named tail'
    assert dict(report.values)['model definitions'] == report.message
    # Frames that go on streaming a rigid body the set does not define: stale, asked again.
    report = feed(good, range(5, 5 + STALE_FRAMES), (*bodies, body(7)))
    assert report.message == 'model definitions stale: the frames stream rigid bodies 7 undefined'
    assert report.level == ERROR and refreshed == [report.message]
    assert feed(good, [20]).message != report.message  # the stream agrees again
    # A set the client refused as inconsistent is the input's problem too.
    natnet.client.definitions_problem = 'model definitions refused: rigid body id 1 twice'
    assert natnet.counters().definitions_problem == natnet.client.definitions_problem


def test_unusable_poses_are_counted_and_latency_comes_from_the_tick_stamps():
    converter = FrameConverter(mapping_of({'link': 0, 'id': 1}, n_links=1), 1)  # ids: no wait
    broken = RigidBody(1, (0.0, 0.0, 0.0), (0.0, 0.0, 0.0, 0.0))
    frame = Frame(1, rigid_bodies=(broken,), camera_mid_exposure=1_000, transmit=1_000 + 2_500_000)
    sample = converter.convert(frame, clock_frequency_hz=1_000_000_000)
    assert sample.links == (None,) and converter.unusable == 1
    assert sample.latency == pytest.approx(0.0025)
    assert converter.convert(Frame(2), 1_000_000_000).latency == 0.0  # no tick stamps


def test_frame_stamps_follow_motives_clock_not_the_receipt_jitter():
    ms = 1_000_000
    clock = FrameClock()
    rng = np.random.default_rng(5)
    motive = 7.0 + 0.01 * np.arange(300)  # 100 Hz on Motive's clock [s]
    base = 1_000_000 * ms  # the local clock's reading of t = 7 s
    delay = (1 + rng.exponential(2.0, motive.size)) * ms  # 1 ms at best, stalls up to ~15 ms
    delay[150] = 25 * ms  # one long stall
    stamps = [
        clock.stamps(base + round((t - 7.0) * 1e9) + int(d), [t])[0]
        for t, d in zip(motive, delay, strict=True)
    ]
    spacing = np.diff(stamps) / ms
    # After the first few frames the offset is the minimal delay: stamps are regular to a
    # fraction of a millisecond (the allowed drift), where the receipts jitter by 25 ms.
    assert np.abs(np.diff(delay) / ms).max() > 20
    assert np.abs(spacing[20:] - 10.0).max() < 0.2
    assert all(
        s <= base + round((t - 7.0) * 1e9) + int(d)
        for s, t, d in zip(stamps, motive, delay, strict=True)
    )
    # Frames that arrive together keep Motive's spacing (plus at most the allowed drift).
    burst = clock.stamps(base + 3100 * ms, [10.00, 10.01, 10.02])
    np.testing.assert_allclose(np.diff(burst), 10 * ms, atol=FrameClock.DRIFT * 10 * ms)
    # A restart (Motive's time goes back) re-learns the offset; stamps still increase.
    after = clock.stamps(base + 4000 * ms, [0.5])
    assert after[0] > burst[-1]


# ---- moving average and rates ---------------------------------------------------------------


def test_moving_average_is_the_causal_mean_of_the_last_frames():
    rng = np.random.default_rng(3)
    values = rng.normal(size=(200, 2))
    window = FrameWindow(2, 25)
    means = []
    for frame, value in enumerate(values):
        window.push(frame, frame * 0.01, value)
        means.append(window.mean())
    expected = np.array([values[max(0, f - 24) : f + 1].mean(axis=0) for f in range(200)])
    np.testing.assert_allclose(means, expected, rtol=0, atol=1e-12)


def test_window_counts_frames_and_skips_missing_values():
    window = FrameWindow(2, 25)
    for frame in range(10):
        window.push(frame, frame * 0.01, np.array([frame, np.nan if frame % 2 else 1.0]))
    np.testing.assert_allclose(window.mean(), [4.5, 1.0])
    window.push(30, 0.30, np.array([100.0, np.nan]))  # frames 10..29 never came
    np.testing.assert_allclose(window.mean(), [np.mean([6, 7, 8, 9, 100]), 1.0])
    window.push(60, 0.60, np.array([5.0, np.nan]))
    assert window.mean()[0] == 5.0 and math.isnan(window.mean()[1])
    assert np.isnan(window.rate()).all()  # one sample left: no rate
    window.clear()
    assert np.isnan(window.mean()).all()


@pytest.mark.parametrize('length', [1, 25])
def test_rate_is_exact_on_a_ramp_with_uneven_times(length):
    window = FrameWindow(1, length)
    times = np.cumsum(np.random.default_rng(1).uniform(0.008, 0.012, 40))
    for frame, time in enumerate(times):
        window.push(frame, time, np.array([0.3 * time - 2.0]))
    assert window.rate()[0] == pytest.approx(0.3, rel=1e-9)
    assert window.mean()[0] == pytest.approx(0.3 * times[-length:].mean() - 2.0)


# ---- the tracker: joint angles, unwrapping, body pose and velocity, loss -------------------


def sample_of(frame, poses, time=None, missing=()):
    links = tuple(
        None if k in missing else PlanarPose(*map(float, pose)) for k, pose in enumerate(poses)
    )
    return MocapSample(frame, frame * 0.01 if time is None else time, links)


def test_joint_angles_body_pose_and_body_velocity_from_link_poses():
    swimmer = Swimmer.prototype_three_link()
    tracker = SwimmerTracker(3, 1, window=25)
    heading, velocity = 0.7, np.array([0.1, 0.05])  # a rigid shape gliding [rad, m/s]
    theta = np.array([0.4, -0.6])
    for frame in range(40):
        t = frame * 0.01
        base = np.array([2.0 + velocity[0] * t, 0.7 + velocity[1] * t, heading])
        state = tracker.update(sample_of(frame, se2.compose(base, link_poses(swimmer, theta))))
    assert state.valid and state.link_valid.all()
    np.testing.assert_allclose(state.joint_angles, theta, atol=1e-12)
    np.testing.assert_allclose(state.joint_rates, 0.0, atol=1e-9)
    centre = (39 - 12) * 0.01  # the 25-frame average describes the window's centre
    np.testing.assert_allclose(state.body_pose, [2.0 + 0.1 * centre, 0.7 + 0.05 * centre, 0.7])
    cos, sin = math.cos(heading), math.sin(heading)
    np.testing.assert_allclose(
        state.body_velocity, [cos * 0.1 + sin * 0.05, -sin * 0.1 + cos * 0.05, 0.0], atol=1e-9
    )
    np.testing.assert_allclose(state.links_raw[1], base)


def test_link_yaws_stay_continuous_and_joints_principal_across_pi():
    tracker = SwimmerTracker(2, 0, window=1)
    yaws, joints = [], []
    for frame in range(40):
        spin = 2.9 + 0.05 * frame  # link 0 heads through +pi; link 1 leads it by more than pi
        state = tracker.update(
            sample_of(frame, [(0, 0, wrap(spin)), (0, 0, wrap(spin + 3.0 + 0.01 * frame))])
        )
        yaws.append(state.links_raw[:, 2].copy())
        joints.append(state.joint_angles[0])
    np.testing.assert_allclose(np.array(yaws)[:, 0], 2.9 + 0.05 * np.arange(40), atol=1e-12)
    # A joint angle is the principal value: past +pi it continues from -pi, on no other branch.
    np.testing.assert_allclose(joints, wrap(3.0 + 0.01 * np.arange(40)), atol=1e-12)
    assert min(joints) < -3.0 and max(joints) < math.pi
    assert state.joint_rates[0] == pytest.approx(1.0)  # 0.01 rad per 10 ms frame


def test_smoothing_averages_unwrapped_angles():
    tracker = SwimmerTracker(2, 0, window=5)
    for frame in range(5):  # yaw 3.04, 3.09, ..., 3.24: crosses +pi
        state = tracker.update(sample_of(frame, [(0, 0, wrap(3.04 + 0.05 * frame)), (0, 0, 0)]))
    assert state.links[0, 2] == pytest.approx(3.14)  # the mean of wrapped values is near 0.6
    assert state.joint_angles[0] == pytest.approx(-3.14)


def test_untracked_links_are_nan_and_flagged_never_held():
    tracker = SwimmerTracker(3, 1, window=25)
    poses = [(0, 0, 0.1), (0.3, 0, 0.2), (0.6, 0, 0.3)]
    for frame in range(5):
        tracker.update(sample_of(frame, poses))
    state = tracker.update(sample_of(5, poses, missing=(2,)))
    assert not state.valid and state.link_valid.tolist() == [True, True, False]
    assert np.isnan(state.links[2]).all() and np.isnan(state.links_raw[2]).all()
    assert state.joint_angles[0] == pytest.approx(0.1) and math.isnan(state.joint_angles[1])
    assert state.body_pose == pytest.approx([0.3, 0, 0.2])
    state = tracker.update(sample_of(6, poses, missing=(1,)))
    assert np.isnan(state.body_pose).all() and np.isnan(state.body_velocity).all()
    assert np.isnan(state.joint_angles).all()
    state = tracker.update(sample_of(7, poses))
    assert state.valid
    assert tracker.stats.untracked == [0, 1, 1]


def test_gaps_are_counted_and_a_restart_clears_the_history():
    tracker = SwimmerTracker(2, 0, window=1)
    first = tracker.update(sample_of(10, [(0, 0, 0), (0, 0, 0)]))
    assert not first.valid and math.isnan(first.joint_rates[0])  # no rate from one sample
    for frame in (11, 12, 14, 15, 17):  # one frame missing: the rate still has two samples
        assert tracker.update(sample_of(frame, [(0, 0, 0), (0, 0, 0)])).valid
    assert not tracker.update(sample_of(20, [(0, 0, 0), (0, 0, 0)])).valid  # two missing
    assert tracker.stats.dropped_frames == 1 + 1 + 2
    state = tracker.update(sample_of(3, [(1, 0, 0), (0, 0, 0)]))  # the server restarted
    assert tracker.stats.restarts == 1 and tracker.stats.dropped_frames == 4
    assert not state.valid and state.links[0, 0] == 1.0
    tracker.update(sample_of(4, [(1, 0, 0), (0, 0, 0)], time=0.0))  # time went back
    assert tracker.stats.restarts == 2


# ---- pose topics: frames from per-link messages --------------------------------------------


def test_pose_messages_group_into_frames_by_stamp():
    assembler = PoseFrameAssembler(3, tolerance=0.002, timeout=0.05)
    pose = PlanarPose(0.0, 0.0, 0.0)
    ms = 1_000_000
    assert assembler.add(2, 1000 * ms, pose) == []
    assert assembler.add(0, 1000 * ms + 1000, pose) == []  # 1 us apart: the same frame
    [(sample, stamp)] = assembler.add(1, 1000 * ms - 1000, pose)
    assert stamp == 1000 * ms and sample.frame_number == 0 and sample.links == (pose,) * 3
    assert sample.time == pytest.approx(1.0)
    # Link 1 misses the frame at 1010 ms: it leaves incomplete once link 1's next frame is
    # complete, and still before it.
    assert assembler.add(0, 1010 * ms, pose) == [] and assembler.add(2, 1010 * ms, pose) == []
    ready = [assembler.add(k, 1020 * ms, pose) for k in range(3)]
    assert ready[:2] == [[], []]
    assert [(s.frame_number, s.links, t) for s, t in ready[2]] == [
        (1, (pose, None, pose), 1010 * ms),
        (2, (pose,) * 3, 1020 * ms),
    ]
    assert assembler.add(1, 1010 * ms, pose) == []  # too late for its frame
    # A link that stops altogether: frames leave after the timeout.
    out = [assembler.add(0, (1030 + 10 * i) * ms, pose) for i in range(7)]
    assert [[s.frame_number for s, _ in o] for o in out] == [[], [], [], [], [], [], [3]]
    assert assembler.stats.incomplete == 2 and assembler.stats.late == 1


# ---- diagnostics ------------------------------------------------------------------------------


def test_health_reports_each_interval():
    now = [0.0]
    health = BridgeHealth(('link_1', 'link_2'), clock=lambda: now[0])
    tracker = SwimmerTracker(2, 0, window=1)
    for frame in range(100):
        state = tracker.update(
            sample_of(
                frame + (frame >= 50) * 3,
                [(0, 0, 0), (0, 0, 0)],
                missing=(1,) if frame % 10 == 5 else (),
            )
        )
        health.record(state, 0.001 * (frame % 3))
    now[0] = 2.0
    report = health.report(tracker.stats, {'input': 'test'})
    values = dict(report.values)
    assert report.level == WARN
    assert values['rate [Hz]'] == '50.0' and values['states'] == '100'
    # 10 untracked; no rate yet in the first frame, nor in the first after 3 dropped frames
    assert values['invalid states'] == '12'
    assert values['untracked links'] == 'link_2 (10)'
    assert values['dropped frames'] == '3' and values['input'] == 'test'
    assert values['age at publish p50 [ms]'] == '1.000'
    assert values['age at publish max [ms]'] == '2.000'
    health.record(tracker.update(sample_of(200, [(0, 0, 0), (0, 0, 0)])), 0.0)
    now[0] = 3.0
    report = health.report(tracker.stats, {})
    assert report.level == WARN and dict(report.values)['dropped frames'] == '97'
    now[0] = 4.0
    assert health.report(tracker.stats, {}).level == ERROR
    health.record(tracker.update(sample_of(201, [(0, 0, 0), (0, 0, 0)])), 0.0)
    assert health.report(tracker.stats, {}).level == OK


# ---- trust: yaw jumps, principal joints, no NaN kept, frame checks ---------------------------


def test_a_flip_is_untracked_for_its_frames_and_a_lasting_one_is_taken_after_pi_over_rate():
    tracker = SwimmerTracker(2, 0, window=1, max_yaw_rate=20.0)
    for frame in range(10):
        state = tracker.update(sample_of(frame, [(0, 0, 0.01 * frame), (0.3, 0, 0.2)]))
    # Motive flips link 1 by half a turn for 15 frames (0.15 s): refused while pi is more
    # than 20 rad/s x the time since the older of its two last accepted yaws (frame 8) plus
    # the 0.2 rad tolerance.
    flips = []
    for frame in range(10, 25):
        state = tracker.update(sample_of(frame, [(0, 0, 0.01 * frame), (0.3, 0, 0.2 + math.pi)]))
        flips.append(state.link_valid.tolist())
    refused = sum(not valid[1] for valid in flips)
    assert refused == math.floor((math.pi - 0.2) / 20.0 / 0.01) - 1  # 13 frames, then taken
    assert all(valid[0] for valid in flips) and tracker.stats.yaw_jumps == [0, refused]
    assert state.link_valid.all() and state.joint_angles[0] == pytest.approx(
        wrap(0.2 + math.pi - 0.24)
    )
    # It flips back: the first frame is a jump again, then the principal value, not 2 pi off.
    state = tracker.update(sample_of(25, [(0, 0, 0.25), (0.3, 0, 0.2)]))
    assert not state.link_valid[1]


LIMITS = (np.array([-1.2, -1.2]), np.array([1.2, 1.2]))  # [rad] the 3-link's joints


@pytest.mark.parametrize('flipped', [0, 1, 2])
def test_a_lasting_flip_is_refused_by_the_joint_limits_for_all_its_frames(flipped):
    # 0.4 s of one link turned by pi (past pi / max_yaw_rate = 0.16 s, when any yaw is
    # plausible again): its joints would read about pi - 0.3 rad, beyond the 1.2 rad limits.
    tracker = SwimmerTracker(3, 1, window=1, max_yaw_rate=20.0, joint_limits=LIMITS)
    truth = [0.1, 0.4, 0.1]  # link yaws [rad]: joints 0.3 and -0.3 rad

    def frame_of(frame: int, flip: bool):
        yaws = [y + (math.pi if flip and k == flipped else 0.0) for k, y in enumerate(truth)]
        return sample_of(frame, [(0.3 * k, 0.0, yaw) for k, yaw in enumerate(yaws)])

    for frame in range(10):
        tracker.update(frame_of(frame, False))
    states = [tracker.update(frame_of(frame, True)) for frame in range(10, 50)]
    assert all(state.link_valid.tolist() == [k != flipped for k in range(3)] for state in states)
    assert tracker.stats.yaw_jumps == [40 if k == flipped else 0 for k in range(3)]
    after = tracker.update(frame_of(50, False))  # the flip ends: the next frame is right
    assert after.link_valid.all()
    assert after.joint_angles == pytest.approx([0.3, -0.3], abs=1e-12)


def test_a_link_first_seen_flipped_is_refused_until_it_agrees_with_its_neighbours():
    tracker = SwimmerTracker(2, 0, window=1, joint_limits=(np.array([-1.0]), np.array([1.0])))
    tracker.update(sample_of(0, [(0, 0, 0.2), (0.3, 0, 0.0)], missing=(1,)))
    flipped = tracker.update(sample_of(1, [(0, 0, 0.2), (0.3, 0, 0.5 + math.pi)]))
    assert flipped.link_valid.tolist() == [True, False]  # the link without a history
    good = tracker.update(sample_of(2, [(0, 0, 0.2), (0.3, 0, 0.5)]))
    assert good.link_valid.all() and good.joint_angles[0] == pytest.approx(0.3)
    # Within the limits plus the 0.3 rad tolerance a joint is taken as measured (a second
    # later, so the rate allows the turn).
    near = tracker.update(sample_of(3, [(0, 0, 0.2), (0.3, 0, 0.2 + 1.25)], time=1.02))
    assert near.link_valid.all() and near.joint_angles[0] == pytest.approx(1.25)


def test_one_accepted_outlier_does_not_make_the_next_good_frame_a_jump():
    tracker = SwimmerTracker(2, 0, window=1, max_yaw_rate=5.0)
    for frame in range(5):
        tracker.update(sample_of(frame, [(0, 0, 0.0), (0, 0, 0.1)]))
    outlier = tracker.update(sample_of(5, [(0, 0, 0.0), (0, 0, 0.1 + 0.24)]))  # within 0.25
    good = tracker.update(sample_of(6, [(0, 0, 0.0), (0, 0, 0.1 - 0.02)]))  # 0.26 from it
    assert outlier.link_valid.all() and good.link_valid.all()
    assert good.joint_angles[0] == pytest.approx(0.08)


def test_joint_angles_re_anchor_to_the_principal_value_after_a_loss():
    tracker = SwimmerTracker(2, 0, window=3, max_yaw_rate=1000.0)  # no yaw-jump refusals
    for frame in range(3):  # the joint near +pi: its smoothed value stays near +-pi
        state = tracker.update(sample_of(frame, [(0, 0, 0.0), (0, 0, wrap(3.1 + 0.03 * frame))]))
    assert abs(state.joint_angles[0]) == pytest.approx(3.13, abs=1e-9)
    state = tracker.update(sample_of(3, [(0, 0, 0.0), (0, 0, 0.0)], missing=(1,)))
    assert math.isnan(state.joint_angles[0])
    for frame in range(4, 8):  # after the loss, the principal value of the relative yaw
        state = tracker.update(sample_of(frame, [(0, 0, 0.0), (0, 0, 0.5)]))
    assert state.joint_angles[0] == pytest.approx(0.5)


def test_non_finite_numbers_never_enter_the_tracker():
    tracker = SwimmerTracker(2, 0, window=5)
    for frame in range(5):
        tracker.update(sample_of(frame, [(0, 0, 0.1), (0, 0, 0.3)]))
    state = tracker.update(sample_of(5, [(0, 0, 0.1), (math.inf, 0, math.nan)]))
    assert state.link_valid.tolist() == [True, False] and state.link_tracked.tolist() == [
        True,
        False,
    ]
    with pytest.raises(ValueError, match='not a finite number'):
        tracker.update(sample_of(6, [(0, 0, 0.1), (0, 0, 0.3)], time=math.nan))
    state = tracker.update(sample_of(7, [(0, 0, 0.1), (0, 0, 0.3)]))
    assert state.valid and state.joint_angles[0] == pytest.approx(0.2)
    assert planar_pose((0, 0, 0), (0.0, math.inf, 0.0, 1.0), 'y') is None
    assert planar_pose((1e9, 0, 0), (0.0, 0.0, 0.0, 1.0), 'z') is None


def test_a_restart_costs_its_first_frames_and_a_stray_frame_only_itself():
    check = FrameCheck()
    frames = [Frame(n, timestamp=n / 100) for n in range(100, 110)]
    assert [check.check(f) for f in frames] == [''] * 10
    assert check.check(Frame(5_000, timestamp=1.095)) == OUT_OF_SEQUENCE  # stray number
    assert check.check(Frame(110, timestamp=1.10)) == ''
    assert check.check(Frame(111, timestamp=1.1101)) == ''  # 1 % of a period off: kept
    assert check.check(Frame(112, timestamp=1.125)) == OUT_OF_SEQUENCE  # half a period off
    assert check.check(Frame(0, timestamp=0.0)) == OUT_OF_SEQUENCE  # Motive restarted...
    restart = [check.check(Frame(n, timestamp=n / 100)) for n in range(1, RESTART_FRAMES + 1)]
    assert restart == [OUT_OF_SEQUENCE] * (RESTART_FRAMES - 1) + ['']  # ...believed once
    #                                                     RESTART_FRAMES frames continue it
    assert check.restarts == 1 and check.dropped == {OUT_OF_SEQUENCE: 2 + RESTART_FRAMES}
    n = RESTART_FRAMES + 1
    assert check.check(Frame(n, timestamp=math.nan)) == TIMESTAMP_NOT_FINITE
    assert check.check(Frame(n + 1, timestamp=(n + 1) / 100)) == ''


def test_health_reports_tracking_quality_and_input_failures():
    now = [0.0]
    health = BridgeHealth(('a', 'b'), clock=lambda: now[0])
    tracker = SwimmerTracker(2, 0, window=1)
    for frame in range(4):
        sample = sample_of(frame, [(0, 0, 0), (0, 0, 0)])
        sample = MocapSample(sample.frame_number, sample.time, sample.links, 0.0, (1e-3, 3e-4))
        health.record(tracker.update(sample), 0.001)
    now[0] = 1.0
    report = health.report(tracker.stats, {}, InputCounters(rejected=2))
    values = dict(report.values)
    assert values['a mean marker error [mm]'] == '1.000'
    assert values['b mean marker error [mm]'] == '0.300'
    assert report.level == WARN and report.message.endswith('2 bad frames')
    now[0] = 2.0
    stopped = health.report(tracker.stats, {}, InputCounters(2, 0, receiving=False))
    assert stopped.level == ERROR and stopped.message == 'mocap input stopped'


PROTOTYPE = Swimmer.prototype_three_link()  # joint offsets l = 0.175 m, base link 1


def chain_sample(
    frame: int, yaws, missing=(), flip=(), shift=None, time=None, turn=None
) -> MocapSample:
    """The prototype's links at the given link yaws, placed by its geometry (joints where
    both links put them); links in `flip` turned by pi about their centres, `shift` (link,
    dx) moves one link's centre, `turn` (link, dyaw) turns one about its centre."""
    yaws = np.asarray(yaws, dtype=float)
    base = np.array([1.0, 0.5, yaws[1]])
    poses = se2.compose(base, link_poses(PROTOTYPE, np.diff(yaws)))
    for k in flip:
        poses[k, 2] += math.pi
    if shift is not None:
        poses[shift[0], 0] += shift[1]
    if turn is not None:
        poses[turn[0], 2] += turn[1]
    return sample_of(frame, [tuple(pose) for pose in poses], time, missing)


@pytest.mark.parametrize('geometry', [False, True], ids=['limits', 'limits and geometry'])
@pytest.mark.parametrize('flipped', [0, 2])
def test_a_lasting_end_link_flip_is_refused_while_its_only_neighbour_drops_out(flipped, geometry):
    # An end link flipped for 40 frames (past pi / max_yaw_rate) while its only neighbour
    # is missing for one frame: with no neighbour to check against, the flipped link has
    # only its own last accepted yaw, which it is pi from; when the neighbour is back, the
    # joint the neighbour shares with the third link confirms the neighbour.
    geometry = {'joint_offsets': PROTOTYPE.l} if geometry else {}
    tracker = SwimmerTracker(3, 1, 1, 20.0, LIMITS, **geometry)
    truth = [0.1, 0.4, 0.1]
    for frame in range(10):
        tracker.update(chain_sample(frame, truth))
    wrong = 0
    for frame in range(10, 50):
        dropout = frame in (30, 41, 42)  # once alone, then two frames in a row
        state = tracker.update(chain_sample(frame, truth, (1,) if dropout else (), (flipped,)))
        expected = [k != flipped and not (dropout and k == 1) for k in range(3)]
        wrong += state.link_valid.tolist() != expected
    assert wrong == 0
    assert tracker.stats.yaw_jumps == [40 if k == flipped else 0 for k in range(3)]
    after = tracker.update(chain_sample(50, truth))
    assert after.link_valid.all()
    assert after.joint_angles == pytest.approx([0.3, -0.3], abs=1e-12)


def test_a_link_whose_centre_moves_faster_than_a_link_can_is_refused():
    tracker = SwimmerTracker(3, 1, 1, 20.0, LIMITS, PROTOTYPE.l)
    truth = [0.1, 0.4, 0.1]
    for frame in range(5):
        tracker.update(chain_sample(frame, truth))
    # Link 2 alone (no neighbour to check its position against) 8 cm away from where it was
    # 10 and 20 ms before (beyond 2 m/s plus 2 cm): refused; 1 cm away is taken.
    jumped = tracker.update(chain_sample(5, truth, missing=(1,), shift=(2, 0.08)))
    assert jumped.link_valid.tolist() == [True, False, False]
    near = tracker.update(chain_sample(6, truth, missing=(1,), shift=(2, 0.01)))
    assert near.link_valid.tolist() == [True, False, True]


def test_a_joint_that_moves_faster_than_its_servo_can_is_refused():
    tracker = SwimmerTracker(3, 1, 1, 20.0, LIMITS, PROTOTYPE.l, np.array([6.0, 6.0]))
    truth = [0.1, 0.4, 0.1]
    for frame in range(5):
        tracker.update(chain_sample(frame, truth))
    # The middle link turned by 0.23 rad about its centre in 10 ms: within the yaw rate, its
    # joints 4 cm from its neighbours' (within a quarter of 0.175 m), but both joints moved
    # by 0.23 rad, beyond 6 rad/s x 10 ms + 0.15 rad: it is the one refused.
    turned = tracker.update(chain_sample(5, truth, turn=(1, 0.23)))
    assert turned.link_valid.tolist() == [True, False, True]
    slow = tracker.update(chain_sample(6, truth, turn=(1, 0.1)))  # 0.1 rad: within the rate
    assert slow.link_valid.all()
    assert slow.joint_angles == pytest.approx([0.4, -0.4])


def test_a_link_re_acquired_alone_is_checked_against_its_last_accepted_yaw():
    tracker = SwimmerTracker(3, 1, 1, 20.0, LIMITS, PROTOTYPE.l)
    truth = [0.1, 0.4, 0.1]
    for frame in range(5):
        tracker.update(chain_sample(frame, truth))
    # Links 1 and 2 are lost for a second; link 2 comes back alone, first flipped (refused
    # however long ago it was last seen), then right (taken: 0.25 rad at most).
    for frame in range(5, 105):
        tracker.update(chain_sample(frame, truth, missing=(1, 2)))
    alone = tracker.update(chain_sample(105, truth, missing=(1,), flip=(2,)))
    assert alone.link_valid.tolist() == [True, False, False]
    alone = tracker.update(chain_sample(106, truth, missing=(1,)))
    assert alone.link_valid.tolist() == [True, False, True]
    back = tracker.update(chain_sample(107, truth))
    assert back.link_valid.all() and back.joint_angles == pytest.approx([0.3, -0.3])


def test_a_link_whose_pose_does_not_meet_its_neighbours_joints_is_refused():
    # The right yaw but the centre 0.2 m off: its joints are not where its neighbours put
    # them (by more than a quarter of the 0.175 m offset), so it is refused, however slowly
    # it got there (a frame a second); 3 cm off is fit error.
    tracker = SwimmerTracker(3, 1, 1, 20.0, LIMITS, PROTOTYPE.l)
    truth = [0.1, 0.4, -0.2]
    for frame in range(5):
        assert tracker.update(chain_sample(frame, truth, time=frame)).link_valid.all()
    for link in range(3):
        frame = 5 + 2 * link
        state = tracker.update(chain_sample(frame, truth, shift=(link, 0.2), time=frame))
        assert state.link_valid.tolist() == [k != link for k in range(3)], link
        state = tracker.update(chain_sample(frame + 1, truth, shift=(link, 0.03), time=frame + 1))
        assert state.link_valid.all(), link
    with pytest.raises(ValueError, match='2 joint offsets for 3 links'):
        SwimmerTracker(3, 1, 1, 20.0, LIMITS, np.array([0.1, 0.1]))


def test_two_stray_frames_in_sequence_are_no_restart():
    # Two corrupt or replayed frames that continue each other (a stale pair, a pair with the
    # same flipped bit in the frame number) are not a new stream: the stream goes on.
    for strays in (
        [Frame(104, timestamp=1.04), Frame(105, timestamp=1.05)],  # replayed
        [Frame(n + (1 << 20), timestamp=n / 100) for n in (110, 111)],  # same bit flipped
        [Frame(110, timestamp=700.0), Frame(111, timestamp=700.01)],  # both times corrupt
    ):
        check = FrameCheck()
        assert [check.check(Frame(n, timestamp=n / 100)) for n in range(100, 110)] == [''] * 10
        assert [check.check(frame) for frame in strays] == [OUT_OF_SEQUENCE] * 2
        assert check.check(Frame(112, timestamp=1.12)) == ''
        assert check.restarts == 0 and check.dropped == {OUT_OF_SEQUENCE: 2}


def test_a_new_stream_is_believed_only_once_frames_in_a_row_continue_it():
    check = FrameCheck()
    for n in range(100, 110):
        check.check(Frame(n, timestamp=n / 100))
    # Motive restarted: its first frames are dropped until RESTART_FRAMES of them follow
    # each other; a stray frame meanwhile costs only itself, not the sequence under way.
    new = [Frame(n, timestamp=n / 100) for n in range(RESTART_FRAMES + 2)]
    assert [check.check(frame) for frame in new[:2]] == [OUT_OF_SEQUENCE] * 2
    assert check.check(Frame(3, timestamp=5_000.0)) == OUT_OF_SEQUENCE
    results = [check.check(frame) for frame in new[2:]]
    assert results == [OUT_OF_SEQUENCE] * (RESTART_FRAMES - 2) + ['', '']
    assert check.restarts == 1 and check.dropped == {OUT_OF_SEQUENCE: RESTART_FRAMES + 1}
    # A sequence whose times do not advance with its numbers is none.
    check = FrameCheck()
    for n in range(100, 110):
        check.check(Frame(n, timestamp=n / 100))
    uneven = [Frame(n, timestamp=0.01 * n * n) for n in range(1, 3 * RESTART_FRAMES)]
    assert {check.check(frame) for frame in uneven} == {OUT_OF_SEQUENCE}
    assert check.restarts == 0


def test_the_natnet_input_thread_raises_its_priority_and_says_once_what_it_got(caplog, monkeypatch):
    monkeypatch.setattr(sys, 'setswitchinterval', lambda _: None)  # the process's, not ours
    mapping = mapping_of(
        {'link': 0, 'name': 'head'}, {'link': 1, 'name': 'mid'}, {'link': 2, 'name': 'tail'}
    )
    natnet = NatNetInput(ClientConfig(), FrameConverter(mapping, 3), lambda s, n: None, int)
    polled = threading.Event()
    seen = {}

    def poll(timeout: float) -> list:
        seen['thread'] = threading.get_native_id()
        seen['policy'] = os.sched_getscheduler(0)
        seen['nice'] = os.getpriority(os.PRIO_PROCESS, seen['thread'])
        polled.set()
        polled.wait(0.01)
        return []

    natnet.client.open = lambda: None
    natnet.client.poll = poll
    natnet.client.close = lambda: None
    with caplog.at_level(logging.INFO, logger='swimmer_driver.mocap.natnet_input'):
        natnet.start()
        assert polled.wait(5.0)
        natnet.stop()
    said = [r.getMessage() for r in caplog.records if 'NatNet input thread' in r.getMessage()]
    assert len(said) == 1, said
    realtime = seen['policy'] in (os.SCHED_FIFO, os.SCHED_RR)
    # what it says is what the thread got: a real-time policy, or a nice value
    assert ('SCHED_' in said[0]) == realtime
    if not realtime:
        assert f'nice {seen["nice"]}' in said[0] or 'unchanged' in said[0]
