"""The replay node, as a process, replaying a recording into a subscriber process over DDS.

Every topic must arrive complete, in order and byte for byte, with the recorded timing
(rate 1: p99 of the inter-arrival error under 5 ms; rate 10: ten times faster), /clock must
follow the recording, and filter, remap, offset, loop and bad input must behave.
"""

import json
import random
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from swimmer_msgs.msg import JointSetpoints, SwimmerState

from swimmer_model.recording.message_schemas import MessageDefinitions
from swimmer_model.recording.reader import recover
from swimmer_model.recording.writer import RecordingWriter, WriterOptions

PEER = Path(__file__).with_name('mcap_subscribe_peer.py')
REPLAY = (sys.executable, '-m', 'swimmer_bringup.nodes.replay')
TIMEOUT = 30.0
MS = 1_000_000
T0 = 1_700_000_000_000_000_000
STATE, SETPOINTS = '/replay_test/state', '/replay_test/setpoints'
TYPES = {STATE: 'swimmer_msgs/msg/SwimmerState', SETPOINTS: 'swimmer_msgs/msg/JointSetpoints'}
QOS = '- {history: keep_last, depth: 100, reliability: reliable, durability: volatile}\n'
TOLERANCE = 5 * MS


def cdr(message) -> bytes:
    """Serialized as DDS delivers it, padded to 4 bytes: as a recorder stores it."""
    data = serialize_message(message)
    return data + bytes(-len(data) % 4)


@pytest.fixture(scope='module')
def recording(tmp_path_factory) -> tuple[Path, dict[str, list[tuple[int, bytes]]]]:
    """2 s of SwimmerState at 100 Hz and JointSetpoints at 50 Hz, each with +-3 ms jitter."""
    path = tmp_path_factory.mktemp('replay') / 'recorded.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=32 * 1024))
    definitions = MessageDefinitions()
    channels = {
        topic: writer.add_topic(topic, definitions.get(kind), QOS) for topic, kind in TYPES.items()
    }
    rng = random.Random(4)
    events = [
        (
            T0 + i * 10 * MS + rng.randint(-3 * MS, 3 * MS),
            STATE,
            cdr(SwimmerState(frame_number=i, joint_angles=[0.01 * i] * 4)),
        )
        for i in range(200)
    ]
    events += [
        (
            T0 + i * 20 * MS + rng.randint(-3 * MS, 3 * MS),
            SETPOINTS,
            cdr(JointSetpoints(cycle=i, position=[0.1] * 4)),
        )
        for i in range(100)
    ]
    events.sort()
    for log_time, topic, data in events:
        writer.write(channels[topic], log_time, log_time, data)
    writer.close()
    recorded = {topic: [(t, d) for t, tp, d in events if tp == topic] for topic in TYPES}
    return path, recorded


def subscriber(spawn, out: Path, *topics: str, until: int | None = None) -> subprocess.Popen:
    kinds = {**TYPES, '/replay_test/copy': TYPES[STATE]}
    peer = spawn(
        sys.executable,
        PEER,
        out,
        *(('--until', until) if until else ()),
        *(f'{t}={kinds[t]}' for t in topics),
    )
    assert peer.stdout.readline().strip() == 'READY'
    return peer


def replay(spawn, *params: str, wait: bool = True) -> subprocess.Popen | tuple[int, str]:
    proc = spawn(*REPLAY, '--ros-args', *(arg for p in params for arg in ('-p', p)))
    if not wait:
        return proc
    output = proc.communicate(timeout=TIMEOUT)[0]
    return proc.returncode, output


def received(peer: subprocess.Popen, out: Path, stop: bool = True) -> tuple[dict, np.ndarray]:
    """What the peer got, by topic, and its /clock; stop it first, or wait for its end."""
    if stop:
        peer.send_signal(signal.SIGINT)
    peer.communicate(timeout=TIMEOUT)
    data = json.loads(out.read_text())
    return {
        topic: [(t, bytes.fromhex(h)) for t, h in messages]
        for topic, messages in data['messages'].items()
    }, np.array(data['clock'])


def timing_errors(arrivals: list[int], log_times: list[int], rate: float) -> np.ndarray:
    """|inter-arrival time - recorded log-time difference / rate| [ns]."""
    return np.abs(np.diff(arrivals) - np.diff(log_times) / rate)


@pytest.mark.flaky(reruns=2)  # timing: passes alone, can fail on a loaded machine
@pytest.mark.ros
def test_every_message_in_order_byte_for_byte_with_its_timing_and_clock(spawn, tmp_path, recording):
    path, recorded = recording
    peer = subscriber(spawn, tmp_path / 'got.json', STATE, SETPOINTS)
    code, log = replay(spawn, f'file:={path}', 'wait_for_subscribers:=1', 'delay:=0.5')
    assert code == 0, log
    got, clock = received(peer, tmp_path / 'got.json')
    errors = []
    for topic, messages in recorded.items():
        assert [d for _, d in got[topic]] == [d for _, d in messages], topic
        errors += list(timing_errors([t for t, _ in got[topic]], [t for t, _ in messages], 1.0))
    assert np.percentile(errors, 99) < TOLERANCE, np.percentile(errors, 99) / MS
    assert f'replay: published 200 messages on {STATE}' in log
    # /clock at 100 Hz carries the recording time, advancing with the wall clock.
    first = min(m[0][0] for m in recorded.values())
    last = max(m[-1][0] for m in recorded.values())
    assert len(clock) == pytest.approx(100 * (last - first) / 1e9, abs=5)
    assert np.all(np.diff(clock[:, 1]) > 0)
    assert clock[0, 1] == first and clock[-1, 1] <= last
    slope = (clock[-1, 1] - clock[0, 1]) / (clock[-1, 0] - clock[0, 0])
    assert slope == pytest.approx(1.0, abs=0.01)


@pytest.mark.ros
def test_rate_10_with_topic_filter_remap_and_start_offset(spawn, tmp_path, recording):
    path, recorded = recording
    peer = subscriber(spawn, tmp_path / 'got.json', '/replay_test/copy', SETPOINTS, STATE)
    code, log = replay(
        spawn,
        f'file:={path}',
        'rate:=10.0',
        'start_offset:=0.5',
        f"topics:=['{STATE}']",
        f"remap:=['{STATE}:=/replay_test/copy']",
        'wait_for_subscribers:=1',
        'delay:=0.5',
        'clock_frequency:=0.0',
    )
    assert code == 0, log
    got, clock = received(peer, tmp_path / 'got.json')
    start = min(m[0][0] for m in recorded.values()) + 500 * MS
    expected = [(t, d) for t, d in recorded[STATE] if t >= start]
    assert [d for _, d in got['/replay_test/copy']] == [d for _, d in expected]
    assert got[STATE] == [] and got[SETPOINTS] == [] and len(clock) == 0
    arrivals = [t for t, _ in got['/replay_test/copy']]
    recorded_span = expected[-1][0] - expected[0][0]
    assert arrivals[-1] - arrivals[0] == pytest.approx(recorded_span / 10, abs=TOLERANCE)
    errors = timing_errors(arrivals, [t for t, _ in expected], 10.0)
    assert np.percentile(errors, 99) < TOLERANCE


@pytest.mark.ros
def test_loop_repeats_the_recording_until_stopped(spawn, tmp_path, recording):
    path, recorded = recording
    one_pass = [d for _, d in recorded[SETPOINTS]]
    peer = subscriber(spawn, tmp_path / 'got.json', SETPOINTS, until=3 * len(one_pass) + 10)
    proc = replay(
        spawn,
        f'file:={path}',
        'rate:=20.0',
        'loop:=true',
        f"topics:=['{SETPOINTS}']",
        'wait_for_subscribers:=1',
        'delay:=0.5',
        wait=False,
    )
    got, _ = received(peer, tmp_path / 'got.json', stop=False)  # it ends after 3+ passes
    assert proc.poll() is None  # still looping
    proc.send_signal(signal.SIGINT)
    log = proc.communicate(timeout=TIMEOUT)[0]
    assert proc.returncode == 0, log
    data = [d for _, d in got[SETPOINTS]]
    assert len(data) >= 3 * len(one_pass) + 10
    assert data == [one_pass[i % len(one_pass)] for i in range(len(data))]
    assert 'Traceback' not in log


@pytest.mark.ros
def test_a_killed_recording_replays_its_complete_chunks(spawn, tmp_path, recording):
    _, recorded = recording
    path = tmp_path / 'killed.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=4096))
    channel = writer.add_topic(STATE, MessageDefinitions().get(TYPES[STATE]), QOS)
    for log_time, data in recorded[STATE]:
        writer.write(channel, log_time, log_time, data)
    # No close(): the file ends after its last complete chunk, as a SIGKILL leaves it.
    kept = [m.data for _, _, m in recover(path)]
    assert 0 < len(kept) < len(recorded[STATE])
    peer = subscriber(spawn, tmp_path / 'got.json', STATE)
    code, log = replay(
        spawn, f'file:={path}', 'rate:=20.0', 'wait_for_subscribers:=1', 'delay:=0.5'
    )
    assert code == 0, log
    assert 'no summary' in log
    got, _ = received(peer, tmp_path / 'got.json')
    assert [d for _, d in got[STATE]] == kept


@pytest.mark.ros
def test_a_recording_corrupt_in_the_middle_ends_the_replay_in_one_line(spawn, tmp_path, recording):
    _, recorded = recording
    path = tmp_path / 'corrupt.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=4096))
    channel = writer.add_topic(STATE, MessageDefinitions().get(TYPES[STATE]), QOS)
    for log_time, data in recorded[STATE]:
        writer.write(channel, log_time, log_time, data)
    writer.close()
    with open(path, 'rb') as stream:
        chunks = sorted(
            make_reader(stream).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset
        )
    damaged = bytearray(path.read_bytes())
    middle = chunks[2].chunk_start_offset + chunks[2].chunk_length // 2
    damaged[middle : middle + 16] = bytes(16)
    path.write_bytes(bytes(damaged))
    code, log = replay(spawn, f'file:={path}', 'rate:=50.0')
    assert code == 1
    assert f'replay: error: {path}: unreadable' in log and 'Traceback' not in log, log
    assert 0 < int(log.split('published ')[1].split()[0]) < len(recorded[STATE])


def bad_recording(kind: str, directory: Path) -> Path:
    """An absent file, a file that is not MCAP, or a recording of a type not installed."""
    path = directory / f'{kind}.mcap'
    if kind == 'text':
        path.write_text('not mcap')
    elif kind == 'unknown_type':
        writer = RecordingWriter(path)
        channel = writer.add_topic('/x', MessageDefinitions().get_or_empty('no_pkg/msg/Thing'))
        writer.write(channel, T0, T0, b'\x00\x01\x00\x00')
        writer.close()
    return path


@pytest.mark.ros
@pytest.mark.parametrize(
    'kind, reason',
    [
        ('absent', 'no such recording'),
        ('text', 'not an MCAP file'),
        ('unknown_type', 'message types not installed'),
    ],
)
def test_bad_recordings_are_refused_in_one_line(spawn, tmp_path, kind, reason):
    code, log = replay(spawn, f'file:={bad_recording(kind, tmp_path)}')
    assert code == 1
    assert reason in log and 'Traceback' not in log, log
    assert len([line for line in log.splitlines() if line.startswith('replay:')]) == 1
