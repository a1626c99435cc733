"""The whole mocap pipeline under corrupt input, in process: NatNet decode, frame check, clock
offset filter, planar fit, tracker, smoothing and SwimmerState building, fed 100,000 seeded
mutations of real packets, each followed by a valid frame whose state must be the truth; and
100,000 bad packets in runs (several in a row: mutations and every kind of bad frame,
replayed and stale frames among them) through the bridge's core, every state it publishes
compared with the truth of its frame.
"""

import math
import os
import random
import socket
import time
from collections import Counter

import numpy as np
import pytest
from mocap_stream import (
    ANGLE_TOLERANCE,
    BAD_KINDS,
    DEFINITIONS,
    MAPPING,
    POSITION_TOLERANCE,
    RATE,
    ROBOT,
    VERSION,
    Motion,
    bad_packet,
    mutated,
)
from std_msgs.msg import Header

from swimmer_driver.mocap.bridge import BridgeCore
from swimmer_driver.mocap.frame_check import PERIOD_TOLERANCE
from swimmer_driver.mocap.natnet_input import FrameConverter, NatNetInput
from swimmer_driver.mocap.tracker import SwimmerTracker
from swimmer_driver.natnet.client import ClientConfig, ClientState
from swimmer_driver.natnet.errors import NatNetError
from swimmer_driver.natnet.frame import Frame
from swimmer_driver.natnet.messages import Connect, RequestModelDef, ServerInfo
from swimmer_driver.natnet.packet import decode_packet, encode_packet, trim_trailing_nuls
from swimmer_driver.nodes.mocap_bridge import state_message
from swimmer_model.config.robot import load_robot
from swimmer_model.physics.se2 import wrap

FUZZ_PACKETS = int(os.environ.get('FUZZ_PACKETS', 100_000))  # the figure by default
DELAY_NS = 1_000_000  # network delay of every packet, plus up to JITTER_NS
JITTER_NS = 1_000_000
UDP_BATCH = 50  # packets sent before the client is polled (far below a socket's buffer)
WARM_UP = 10  # valid frames before any bad one
JOINTS = ['joint_1', 'joint_2']


class Pipeline:
    """NatNetInput's frame handling with the bridge's tracking and message building."""

    def __init__(self) -> None:
        self.tracker = SwimmerTracker(3, 0, window=1)
        self.input = NatNetInput(ClientConfig(), FrameConverter(MAPPING, 3), self.sink, int)
        self.states: dict[int, tuple] = {}  # the last frame's
        self.undecodable = 0
        self.worst = 0.0  # [s] the longest one packet took
        self.times: list[float] = []

    def sink(self, sample, stamp_ns: int) -> None:
        state = self.tracker.update(sample)
        header = Header(frame_id='pool')
        header.stamp.sec, header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        self.states = {state.frame_number: (state, state_message(state, header, JOINTS), stamp_ns)}

    def feed(self, packet: bytes, received_ns: int) -> None:
        started = time.perf_counter()
        try:
            message = decode_packet(packet, VERSION)
        except NatNetError:
            self.undecodable += 1
            message = None
        if isinstance(message, Frame):
            self.input.handle([message], received_ns, DEFINITIONS, 1_000_000_000)
        elapsed = time.perf_counter() - started
        self.times.append(elapsed)


def received_at(frame: int, rng: random.Random) -> int:
    return round(Motion.time(frame) * 1e9) + DELAY_NS + rng.randrange(JITTER_NS)


def wrong(pipeline: Pipeline, motion: Motion, frame: int, received_ns: int) -> list[str]:
    """What is wrong with the state of a valid frame (nothing: [])."""
    entry = pipeline.states.get(frame)
    if entry is None:
        return ['no state']
    state, msg, stamp_ns = entry
    truth = motion.links(frame)
    problems = []
    if not state.link_valid.all():
        problems.append(f'links untracked {state.link_valid.tolist()}')
    raw = state.links_raw
    if not np.allclose(raw[:, :2], truth[:, :2], atol=POSITION_TOLERANCE):
        problems.append('positions')
    if np.abs(wrap(raw[:, 2] - truth[:, 2])).max(initial=0) > ANGLE_TOLERANCE:
        problems.append('yaws')
    if not np.abs(np.array(msg.joint_angles) - motion.theta(frame)).max() <= ANGLE_TOLERANCE:
        problems.append(f'joints {msg.joint_angles} vs {motion.theta(frame).tolist()}')
    if not np.abs(msg.body_pose.theta - truth[0, 2]) % (2 * math.pi) <= ANGLE_TOLERANCE:
        problems.append('heading')
    if not all(math.isfinite(v) for v in msg.joint_angles):
        problems.append('NaN joint')
    if not received_ns - DELAY_NS - JITTER_NS <= stamp_ns <= received_ns:
        problems.append(f'stamp {stamp_ns - received_ns} ns from receipt')
    return problems


def test_fuzzed_packets_never_escape_and_the_next_valid_frame_is_the_truth() -> None:
    rng = random.Random(1313)
    motion = Motion()
    pipeline = Pipeline()
    wrong_after = Counter()
    for frame in range(2 * FUZZ_PACKETS):
        if frame % 2:
            received_ns = received_at(frame, rng)
            pipeline.feed(motion.packet(frame), received_ns)
            problems = wrong(pipeline, motion, frame, received_ns)
            if problems and frame > 1:
                wrong_after[problems[0]] += 1
        else:
            pipeline.feed(mutated(motion.packet(frame), rng), received_at(frame, rng))
    dropped = pipeline.input.check.dropped
    times = np.array(pipeline.times)
    print(
        f'\nfuzz: {FUZZ_PACKETS} mutated packets through the pipeline; '
        f'{pipeline.undecodable} undecodable; dropped by check {dict(dropped)}; '
        f'states wrong after a bad frame: {sum(wrong_after.values())} {dict(wrong_after)}; '
        f'per packet p50 {np.median(times) * 1e6:.0f} us, p99 {np.percentile(times, 99) * 1e6:.0f}'
        f' us, worst {times.max() * 1e3:.2f} ms'
    )
    assert pipeline.input.sink_errors == 0  # nothing raised inside the pipeline either
    assert not wrong_after
    assert pipeline.undecodable + pipeline.input.check.dropped_total > FUZZ_PACKETS // 3


@pytest.mark.parametrize('kind', BAD_KINDS)
def test_each_kind_of_bad_frame_is_refused_and_the_next_one_is_right(kind: str) -> None:
    rng = random.Random(kind)
    motion = Motion()
    pipeline = Pipeline()
    for frame in range(20):
        pipeline.feed(motion.packet(frame), received_at(frame, rng))
    for frame in range(20, 400, 4):  # a bad frame, then three valid ones, 95 times
        before = pipeline.tracker.stats.yaw_jumps.copy(), pipeline.input.check.dropped_total
        pipeline.feed(bad_packet(kind, motion, frame, rng), received_at(frame, rng))
        refused = (
            pipeline.undecodable
            + pipeline.input.check.dropped_total
            - before[1]
            + sum(pipeline.tracker.stats.yaw_jumps)
            - sum(before[0])
        )
        assert refused, f'{kind} at frame {frame} was used'
        pipeline.undecodable = 0
        for valid in range(frame + 1, frame + 4):
            received_ns = received_at(valid, rng)
            pipeline.feed(motion.packet(valid), received_ns)
            assert wrong(pipeline, motion, valid, received_ns) == [], (kind, valid)


# A corrupt float that leaves a link where it could be cannot be told from the truth in one
# frame (NatNet carries no checksum): its joints within a quarter of the joint offset of its
# neighbours' (4.4 cm, 0.25 rad) and within their servos' rate of their last angles (plus
# 0.15 rad), or with no neighbour measured, its centre within 2 m/s (plus 2 cm) of its last
# two accepted positions and its yaw within 0.25 rad. A state is wrong when a value it flags
# valid is further off than that, or its stamp is not its frame's.
WRONG_POSITION = 0.1  # [m]
WRONG_ANGLE = 0.3  # [rad]
STAMP_SLACK_NS = round(PERIOD_TOLERANCE / RATE * 1e9)  # a frame time may be off by this


def published_wrong(motion: Motion, state, stamp_ns: int, exact: bool) -> str:
    """What is wrong with a published state, compared with the truth of its frame number
    ('' if nothing); exact: to float32 rounding, else beyond WRONG_POSITION / WRONG_ANGLE."""
    frame = state.frame_number
    position, angle = (
        (POSITION_TOLERANCE, ANGLE_TOLERANCE) if exact else (WRONG_POSITION, WRONG_ANGLE)
    )
    truth, valid = motion.links(frame), state.link_valid
    raw = state.links_raw[valid]
    if np.abs(raw[:, :2] - truth[valid, :2]).max(initial=0.0) > position:
        return 'position'
    if np.abs(wrap(raw[:, 2] - truth[valid, 2])).max(initial=0.0) > angle:
        return 'yaw'
    joints = np.isfinite(state.joint_angles)
    if np.abs(state.joint_angles - motion.theta(frame))[joints].max(initial=0.0) > angle:
        return 'joint angle'
    ideal_ns = round(Motion.time(frame) * 1e9) + DELAY_NS
    if not ideal_ns - STAMP_SLACK_NS <= stamp_ns <= ideal_ns + JITTER_NS + STAMP_SLACK_NS:
        return 'stamp'
    return ''


def runs_of_bad_packets(rng: random.Random, motion: Motion, count: int, mutations: bool):
    """(frame, packet) of a stream that starts with WARM_UP valid frames (the first frame
    is the stream's start, taken as it comes), then `count` bad packets come 1 to 5 in a row
    (so two of them can continue each other: a replayed pair, the same bit flipped twice),
    then 1 to 5 valid ones; a bad packet is a bad frame of one of BAD_KINDS or, with
    `mutations`, half of the time a random mutation."""
    for frame in range(WARM_UP):
        yield frame, motion.packet(frame)
    frame, bad = WARM_UP, 0
    while bad < count:
        for corrupt in [True] * rng.randint(1, 5) + [False] * rng.randint(1, 5):
            packet = motion.packet(frame)
            if corrupt:
                bad += 1
                if mutations and rng.random() < 0.5:
                    packet = mutated(packet, rng)
                else:
                    packet = bad_packet(rng.choice(BAD_KINDS), motion, frame, rng)
            yield frame, packet
            frame += 1


class CheckedCore:
    """The bridge's input handling and core (the robot's joint limits, offsets and rates),
    every state it publishes compared with the truth of its frame."""

    def __init__(self, config: ClientConfig, exact: bool) -> None:
        self.motion, self.exact = Motion(), exact
        self.core = BridgeCore(load_robot(ROBOT), 1, 20.0, int)
        self.input = NatNetInput(config, FrameConverter(MAPPING, 3), self.sink, int)
        self.published = 0
        self.last_valid = -1  # the frame number of the last valid state
        self.wrong: Counter[str] = Counter()
        self.examples: list[tuple] = []  # (frame number, what is wrong, link pose errors)

    def sink(self, sample, stamp_ns: int) -> None:
        self.core.handle(sample, stamp_ns, lambda state: self.judge(state, stamp_ns))

    def judge(self, state, stamp_ns: int) -> None:
        self.published += 1
        self.last_valid = state.frame_number if state.valid else self.last_valid
        problem = published_wrong(self.motion, state, stamp_ns, self.exact)
        if problem:
            self.wrong[problem] += 1
            error = state.links_raw - self.motion.links(state.frame_number)
            self.examples.append((state.frame_number, problem, np.round(error, 3).tolist()))

    def summary(self, what: str, bad: int, frames: int) -> str:
        check = self.input.check
        return (
            f'\n{what}: {bad} bad packets among {frames}; {self.published} states published, '
            f'{sum(self.wrong.values())} wrong {dict(self.wrong)}; dropped by check '
            f'{dict(check.dropped)}; {check.restarts} restarts; links refused '
            f'{self.core.tracker.stats.yaw_jumps}'
        )

    def assert_never_wrong(self, frames: int) -> None:
        assert self.core.unhandled == 0 and self.input.sink_errors == 0
        assert not self.wrong, self.examples[:10]
        assert self.input.check.restarts == 0 and self.core.tracker.stats.restarts == 0
        assert self.published > frames // 3


def test_runs_of_bad_frames_never_publish_a_wrong_state() -> None:
    rng = random.Random(17)
    checked = CheckedCore(ClientConfig(), exact=True)
    count = FUZZ_PACKETS // 4
    frames = 0
    for frames, packet in runs_of_bad_packets(rng, checked.motion, count, mutations=False):
        try:
            message = decode_packet(packet, VERSION)
        except NatNetError:
            continue
        if isinstance(message, Frame):
            checked.input.handle([message], received_at(frames, rng), DEFINITIONS, 1_000_000_000)
    print(checked.summary('runs of bad frames', count, frames + 1))
    checked.assert_never_wrong(frames)


class LoopbackMotive:
    """A unicast Motive on a loopback UDP socket: answers connect and model requests from
    its command port, and sends the test's packets to the client that asked for models."""

    def __init__(self) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.bind(('127.0.0.1', 0))
        self.sock.setblocking(False)
        self.port = self.sock.getsockname()[1]
        self.client: tuple[str, int] | None = None

    def answer(self) -> None:
        info = ServerInfo('Motive', VERSION, VERSION, 1_000_000_000, 1511, False, '239.255.42.99')
        while True:
            try:
                data, address = self.sock.recvfrom(65535)
            except BlockingIOError:
                return
            request = decode_packet(trim_trailing_nuls(data), VERSION)
            if isinstance(request, Connect):
                self.sock.sendto(encode_packet(info, VERSION), address)
            elif isinstance(request, RequestModelDef):
                self.sock.sendto(encode_packet(DEFINITIONS, VERSION), address)
                self.client = address


def send_and_handle(motive: LoopbackMotive, checked: CheckedCore, packets, last: int) -> None:
    """Send the packets to the client and hand its frames to the input until frame `last`
    (a valid one, the batch's newest) has arrived, all received at its ideal time."""
    for packet in packets:
        motive.sock.sendto(packet, motive.client)
    client, received_ns = checked.input.client, round(Motion.time(last) * 1e9) + DELAY_NS
    deadline = time.monotonic() + 2.0
    while time.monotonic() < deadline:
        frames = client.poll(0.05)
        motive.answer()
        info = client.server_info
        checked.input.handle(frames, received_ns, client.model_definitions, info.clock_frequency_hz)
        if any(frame.frame_number == last for frame in frames):
            return
    raise AssertionError(f'frame {last} did not arrive')


def test_runs_of_bad_packets_over_udp_never_publish_a_wrong_state() -> None:
    # FUZZ_PACKETS bad packets (bad frames and random mutations, in runs) sent over loopback
    # UDP to the NatNet client, its frames through the bridge's input and core: no crash,
    # no state published wrong, and the input recovers (the last frames are the truth).
    rng = random.Random(23)
    motive = LoopbackMotive()
    config = ClientConfig('127.0.0.1', motive.port, multicast=False, local_address='127.0.0.1')
    checked = CheckedCore(config, exact=False)
    client = checked.input.client
    deadline = time.monotonic() + 10.0
    while client.state is not ClientState.STREAMING and time.monotonic() < deadline:
        client.poll(0.01)
        motive.answer()
    assert client.state is ClientState.STREAMING
    batch: list[bytes] = []
    frames = 0
    for frames, packet in runs_of_bad_packets(rng, checked.motion, FUZZ_PACKETS, True):
        batch.append(packet)
        full = len(batch) >= UDP_BATCH or frames < WARM_UP  # the warm-up one by one
        if full and packet == checked.motion.packet(frames):
            send_and_handle(motive, checked, batch, frames)
            batch = []
    recovery = range(frames + 1, frames + 21)
    send_and_handle(
        motive, checked, batch + [checked.motion.packet(n) for n in recovery], recovery[-1]
    )
    client.close()
    motive.sock.close()
    print(checked.summary('udp runs of bad packets and mutations', FUZZ_PACKETS, frames + 21))
    checked.assert_never_wrong(frames)
    assert checked.last_valid == recovery[-1]  # recovered
    assert checked.input.counters().definitions_problem == ''
