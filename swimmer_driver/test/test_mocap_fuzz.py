"""The whole mocap pipeline under corrupt input, in process: NatNet decode, frame check, clock
offset filter, planar fit, tracker, smoothing and SwimmerState building, fed 100,000 seeded
mutations of real packets, each followed by a valid frame whose state must be the truth.
"""

import math
import os
import random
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
    VERSION,
    Motion,
    bad_packet,
    mutated,
)
from std_msgs.msg import Header

from swimmer_driver.mocap.natnet_input import FrameConverter, NatNetInput
from swimmer_driver.mocap.tracker import SwimmerTracker
from swimmer_driver.natnet.client import ClientConfig
from swimmer_driver.natnet.errors import NatNetError
from swimmer_driver.natnet.frame import Frame
from swimmer_driver.natnet.packet import decode_packet
from swimmer_driver.nodes.mocap_bridge import state_message
from swimmer_model.physics.se2 import wrap

FUZZ_PACKETS = int(os.environ.get('FUZZ_PACKETS', 100_000))  # the figure by default
DELAY_NS = 1_000_000  # network delay of every packet, plus up to JITTER_NS
JITTER_NS = 1_000_000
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
