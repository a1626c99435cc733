"""The bring-up tools' rig I/O without a rig: the mocap monitor fed NatNet frames directly
(the mocap bridge's frame checks and conversion, then the per-link records), and the
channel profiles the frame streamer sends. No sockets, no sleeps."""

import math

import pytest

from swimmer_bringup.bringup.rig_io import MocapMonitor, ProfileFrames, joint_angles, link_poses
from swimmer_driver.mocap.mapping import MocapMapping, RigidBodyEntry
from swimmer_driver.mocap.planar import yaw_quaternion
from swimmer_driver.natnet.client import ClientConfig
from swimmer_driver.natnet.frame import Frame, RigidBody
from swimmer_driver.servo.multi import MultiFrame

RATE = 100.0  # [Hz]
MAPPING = MocapMapping('z', tuple(RigidBodyEntry(link=k, id=k + 1) for k in range(3)))


def body(link: int, yaw: float, **changes) -> RigidBody:
    values = {
        'id': link + 1,
        'position': (1.0 + 0.2 * link, 0.5, 0.01),
        'orientation': yaw_quaternion(yaw),
        'mean_error': 2e-4,
    }
    return RigidBody(**(values | changes))


def frame(n: int, bodies) -> Frame:
    return Frame(frame_number=n, rigid_bodies=tuple(bodies), timestamp=n / RATE)


def monitor_fed(frames) -> MocapMonitor:
    monitor = MocapMonitor(ClientConfig(multicast=False), MAPPING, 3)
    for f in frames:
        monitor.input.handle([f], round((10.0 + f.timestamp) * 1e9), None, 0)
    return monitor


def test_records_hold_each_links_body_in_the_pool_frame():
    tilted = (math.sin(0.05), 0.0, 0.0, math.cos(0.05))  # 0.1 rad about x
    monitor = monitor_fed(
        [
            frame(1, [body(0, 0.1), body(1, 0.3), body(2, 0.2)]),
            frame(2, [body(0, 0.1), body(1, 0.3, tracking_valid=False), body(2, 0.2)]),
            frame(3, [body(0, 0.1, orientation=tilted), body(2, 0.2)]),
        ]
    )
    first, untracked, tilt = monitor.records
    assert [r.frame_number for r in monitor.records] == [1, 2, 3]
    assert first.t == pytest.approx(10.01) and first.motive_time == pytest.approx(0.01)
    assert [b.yaw for b in first.links] == pytest.approx([0.1, 0.3, 0.2])
    assert first.links[1].position == pytest.approx((1.2, 0.5, 0.01))
    assert all(b.tracked and b.tilt == pytest.approx(0.0, abs=1e-7) for b in first.links)
    assert first.links[0].mean_error == pytest.approx(2e-4)
    assert not untracked.links[1].tracked and untracked.links[1] is not None  # streamed
    assert tilt.links[1] is None  # not streamed
    assert tilt.links[0].tilt == pytest.approx(0.1)
    times, angles = joint_angles(monitor.records)
    assert times.tolist() == [first.t] and angles[0].tolist() == pytest.approx([0.2, -0.1])
    assert link_poses(first)[:, 2].tolist() == pytest.approx([0.1, 0.3, 0.2])
    assert link_poses(untracked) is None


def test_frames_the_bridge_would_drop_are_no_records():
    monitor = monitor_fed(
        [
            frame(1, [body(k, 0.0) for k in range(3)]),
            frame(2, [body(0, 0.0, position=(math.nan, 0.0, 0.0)), body(1, 0.0), body(2, 0.0)]),
            frame(3, [body(0, 0.0, orientation=(0.0, 0.0, 0.0, 3.0)), body(1, 0.0)]),
            frame(4, [body(k, 0.0) for k in range(3)]),
        ]
    )
    assert [r.frame_number for r in monitor.records] == [1, 4]
    assert monitor.input.check.dropped_total == 2


def test_profiles_are_functions_of_the_time_since_they_were_set():
    now = [5.0]
    template = MultiFrame((1024,) * 16, rx_num=3)
    frames = ProfileFrames(template, lambda: now[0])
    assert frames.frame_at(6.0) == (template, None)
    start = frames.set(lambda t: (1024 + round(100 * t),) + (1024,) * 15)
    assert start == 5.0
    frame, command = frames.frame_at(5.5)
    assert command is None and frame.rx_num == 3 and frame.channels[0] == 1074
