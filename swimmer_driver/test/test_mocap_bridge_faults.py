"""mocap_bridge as a process against a scripted Motive over loopback UDP that mixes bad frames
(NaN and infinite timestamps and quaternions, 180-degree flips, wrong counts, truncations,
stray frame numbers) and randomly corrupted datagrams into a valid stream: the bridge keeps
publishing, every valid frame's state is the truth, and /diagnostics counts what it refused.
Also the input path's own failure: reported at ERROR, the input restarts by itself.
"""

import random
import select
import socket
import threading
import time

import numpy as np
import pytest
from diagnostic_msgs.msg import DiagnosticArray
from mocap_stream import (
    ANGLE_TOLERANCE,
    BAD_KINDS,
    DEFINITIONS,
    MAPPING,
    POSITION_TOLERANCE,
    VERSION,
    Motion,
    bad_packet,
    flipped,
    mutated,
)
from ros_probe import wait_until
from swimmer_msgs.msg import SwimmerState
from test_mocap_bridge import ROBOT, bridge, stop  # noqa: F401
from test_natnet_client import running, server_config

from swimmer_driver.mocap.diagnostics import ERROR, BridgeHealth
from swimmer_driver.mocap.mapping import MocapMapping
from swimmer_driver.mocap.natnet_input import FrameConverter, NatNetInput
from swimmer_driver.mocap.tracker import TrackerStats
from swimmer_driver.natnet.client import ClientConfig
from swimmer_driver.natnet.messages import Connect, KeepAlive, RequestModelDef, ServerInfo
from swimmer_driver.natnet.packet import decode_packet, encode_packet, trim_trailing_nuls
from swimmer_model.physics.se2 import wrap
from swimmer_model.ros.qos import DATA_QOS

pytestmark = pytest.mark.ros

SEND_RATE = 250.0  # [Hz] wall-clock rate of the script (Motive times stay 100 Hz)
WARM_UP = 60  # frames before anything goes wrong
FRAMES = 1000


class ScriptedMotive:
    """Answers the handshake like Motive (unicast, NatNet 4.1) and then sends `packets`, one
    per 1/SEND_RATE s, to the client that connected."""

    def __init__(self, packets: list[bytes]) -> None:
        self.packets = packets
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.port = self.sock.getsockname()[1]
        self.sent = 0
        self.go = threading.Event()  # stream only once the test listens
        self._client = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()
        self.sock.close()

    def _run(self) -> None:
        info = ServerInfo('Motive', VERSION, VERSION, 1_000_000_000, 1511, False, '239.255.42.99')
        next_send = time.monotonic()
        while not self._stop.is_set():
            ready, _, _ = select.select([self.sock], [], [], 0.002)
            if ready:
                data, address = self.sock.recvfrom(65535)
                request = decode_packet(trim_trailing_nuls(data), VERSION)
                if isinstance(request, Connect):
                    self.sock.sendto(encode_packet(info, VERSION), address)
                elif isinstance(request, RequestModelDef):
                    self.sock.sendto(encode_packet(DEFINITIONS, VERSION), address)
                    self._client = address
                elif not isinstance(request, KeepAlive):
                    raise AssertionError(f'unexpected request {request}')
            now = time.monotonic()
            streaming = self._client and self.go.is_set() and self.sent < len(self.packets)
            if streaming and now >= next_send:
                self.sock.sendto(self.packets[self.sent], self._client)
                self.sent += 1
                next_send = max(next_send + 1.0 / SEND_RATE, now - 0.05)


def run_bridge(ros_probe, bridge, tmp_path, packets):  # noqa: F811
    mocap = tmp_path / 'mocap.yaml'
    entries = [{'link': e.link, 'name': e.name, 'id': e.id} for e in MAPPING.entries]
    mocap.write_text(f'mocap:\n  up_axis: y\n  rigid_bodies: {entries}\n'.replace("'", '"'))
    states = ros_probe.collect(SwimmerState, '/swimmer/state', DATA_QOS, stamped=True)
    diagnostics = ros_probe.collect(DiagnosticArray, '/diagnostics', 10, stamped=True)
    with ScriptedMotive(packets) as motive:
        proc = bridge(
            robot_config=ROBOT,
            mocap_config=mocap,
            server_address='127.0.0.1',
            command_port=motive.port,
            smoothing_window=1,
            diagnostics_period=0.5,
        )
        wait_until(lambda: ros_probe.matched_publishers('/swimmer/state'), 'the bridge', 30.0)
        motive.go.set()
        wait_until(lambda: motive.sent == len(packets), 'the script sent', 60.0)
        time.sleep(0.5)
        count = len(diagnostics)
        wait_until(lambda: len(diagnostics) >= count + 1, 'a diagnostics period', 30.0)
    out, err = stop(proc)
    return {msg.frame_number: msg for _, msg in states}, diagnostics, err


def seen_from(by_frame: dict) -> int:
    """The first frame to judge: after the warm-up, and from the first state this probe
    got (DDS may match the bridge's writer to it a few states after the probe saw the
    writer; what the bridge did with those frames its diagnostics count)."""
    first = min(by_frame)
    assert first < FRAMES // 4, f'the first state came at frame {first}'
    return max(WARM_UP, first)


def assert_truth(motion: Motion, msg: SwimmerState, frame: int) -> None:
    truth = motion.links(frame)
    raw = np.array([(p.x, p.y, p.yaw) for p in msg.links_raw])
    assert all(p.valid and p.tracked for p in msg.links), frame
    assert np.abs(raw[:, :2] - truth[:, :2]).max() < POSITION_TOLERANCE, frame
    assert np.abs(wrap(raw[:, 2] - truth[:, 2])).max() < ANGLE_TOLERANCE, frame
    assert np.abs(np.array(msg.joint_angles) - motion.theta(frame)).max() < ANGLE_TOLERANCE
    assert [p.mean_error for p in msg.links] == pytest.approx([3e-4] * 3, rel=1e-6)


def totals(diagnostics) -> dict[str, str]:
    return {kv.key: kv.value for kv in diagnostics[-1][1].status[0].values}


def test_bad_frames_mixed_into_a_stream_are_refused_and_the_rest_is_the_truth(
    ros_probe,
    bridge,  # noqa: F811
    tmp_path,
):
    rng = random.Random(13)
    motion = Motion()
    packets, bad, flips = [], set(), set()
    for frame in range(FRAMES):
        slot = frame - WARM_UP
        if slot >= 0 and slot % 10 == 0:  # a bad frame of each kind in turn
            kind = BAD_KINDS[(slot // 10) % len(BAD_KINDS)]
            packets.append(bad_packet(kind, motion, frame, rng))
            bad.add(frame)
        elif slot >= 0 and slot % 50 in (5, 6, 7):  # a 3-frame Motive flip of the tail link
            packets.append(encode_packet(flipped(motion.frame(frame), 2), VERSION))
            flips.add(frame)
        else:
            packets.append(motion.packet(frame))
    by_frame, diagnostics, err = run_bridge(ros_probe, bridge, tmp_path, packets)

    valid = [f for f in range(seen_from(by_frame), FRAMES) if f not in bad | flips]
    assert set(valid) <= set(by_frame), sorted(set(valid) - set(by_frame))[:10]
    for frame in valid:
        assert_truth(motion, by_frame[frame], frame)
    for frame in flips:  # the flipped link is untracked in those frames, the others are right
        msg = by_frame[frame]
        assert [p.valid for p in msg.links] == [True, True, False]
        assert [p.tracked for p in msg.links] == [True, True, True]
        assert msg.joint_angles[0] == pytest.approx(motion.theta(frame)[0], abs=ANGLE_TOLERANCE)
    values = totals(diagnostics)
    refused = int(values['frames dropped by check']) + int(values['decode errors'])
    flip_kind = sum(1 for f in bad if BAD_KINDS[((f - WARM_UP) // 10) % len(BAD_KINDS)] == 'flip')
    assert refused == len(bad) - flip_kind
    assert int(values['dropped: timestamp not finite']) > 0
    assert int(values['dropped: orientation not finite or not a unit quaternion']) > 0
    assert int(values['input failures']) == 0 and values['unhandled samples'] == '0'
    assert values['unhandled frames'] == '0' and 'Traceback' not in err
    warned = [d.status[0] for _, d in diagnostics if d.status[0].level == b'\x01']
    assert any('bad frames' in status.message for status in warned)
    assert any(
        'link_3' in {kv.key: kv.value for kv in status.values}['yaw jumps refused']
        for status in warned
    )
    print(
        f'\nbridge: {len(bad)} bad frames and {len(flips)} flipped frames among {FRAMES}; '
        f'{refused} dropped ({ {k: v for k, v in values.items() if k.startswith("dropped:")} }, '
        f'{values["decode errors"]} undecodable); {len(valid)} valid frames all the truth'
    )


def test_udp_fuzz_through_the_running_bridge(ros_probe, bridge, tmp_path):  # noqa: F811
    rng = random.Random(1311)
    motion = Motion()
    packets, corrupted = [], set()
    for frame in range(FRAMES):
        if frame >= WARM_UP and frame % 2 == 0:
            packets.append(mutated(motion.packet(frame), rng))
            corrupted.add(frame)
        else:
            packets.append(motion.packet(frame))
    by_frame, diagnostics, err = run_bridge(ros_probe, bridge, tmp_path, packets)
    valid = [f for f in range(seen_from(by_frame), FRAMES) if f not in corrupted]
    assert set(valid) <= set(by_frame)
    for frame in valid:
        assert_truth(motion, by_frame[frame], frame)
    values = totals(diagnostics)
    assert int(values['input failures']) == 0 and values['unhandled frames'] == '0'
    assert values['unhandled samples'] == '0' and 'Traceback' not in err
    rejected = int(values['frames dropped by check']) + int(values['decode errors'])
    assert rejected > len(corrupted) // 3
    print(f'\nudp fuzz: {len(corrupted)} corrupted datagrams, {rejected} refused, 0 wrong')


def test_a_failing_input_path_is_an_error_and_restarts_by_itself():
    with running(server_config()) as server:
        config = ClientConfig('127.0.0.1', server.command_port, multicast=False)
        converter = FrameConverter(MocapMapping('z', ()), 0)  # frames only, no links
        natnet = NatNetInput(config, converter, lambda sample, stamp: None, time.monotonic_ns)
        broken = natnet.client

        def poll(timeout: float) -> list:
            raise OSError('network is down')

        broken.poll = poll
        natnet.start()
        try:
            wait_until(lambda: natnet.failures and natnet.client is not broken, 'a restart', 10.0)
            wait_until(lambda: natnet.client.stats.frames > 10, 'frames again', 10.0)
            assert natnet.running  # the same thread, receiving again
            health = BridgeHealth(())
            report = health.report(TrackerStats(), natnet.status(), natnet.counters())
            assert report.level == ERROR
            assert report.message == 'mocap input failed 1 times: restarted'
            assert dict(report.values)['last input failure'] == 'OSError: network is down'
            later = health.report(TrackerStats(), {}, natnet.counters())  # the next interval
            assert dict(later.values)['input failures'] == '0'
        finally:
            natnet.stop()
    assert natnet.failures == 1
