"""The recorder node, as a process, recording a publisher process over real DDS.

It must keep every message sent (counts, order, bytes decodable from the file's schemas
alone), close a complete file on SIGINT or SIGTERM (split into parts if asked), leave a
recoverable one when killed, and refuse bad configuration in one line.
"""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader

from swimmer_model.recording.message_schemas import MessageDefinitions, parse_offered_qos
from swimmer_model.recording.reader import MAGIC, Recording, read_topics, recording_files, recover

pytestmark = pytest.mark.ros

PEER = Path(__file__).with_name('mcap_publish_peer.py')
ROBOT = Path(__file__).resolve().parents[1] / 'config' / 'robot_5link.yaml'
RECORDER = (sys.executable, '-m', 'swimmer_bringup.nodes.recorder')
TIMEOUT = 30.0  # s for a process to finish, on a loaded 2-core machine
TYPES = {
    'state': 'swimmer_msgs/msg/SwimmerState',
    'setpoints': 'swimmer_msgs/msg/JointSetpoints',
    'late': 'swimmer_msgs/msg/LinkPose',
}


def recorder(spawn, *params: str) -> subprocess.Popen:
    return spawn(*RECORDER, '--ros-args', *(arg for p in params for arg in ('-p', p)))


def sent_counts(peer: subprocess.Popen) -> dict[str, int]:
    """The peer's JSON line of counts, once it has published everything."""
    for line in peer.stdout:
        if line.startswith('{'):
            return json.loads(line)
    raise AssertionError(f'the publisher peer ended with {peer.wait()} and no counts')


def stop(proc: subprocess.Popen, sig: signal.Signals | None = None) -> tuple[int, str]:
    """Send sig (if any), wait for the exit; the exit code and the output."""
    if sig is not None:
        proc.send_signal(sig)
    output = proc.communicate(timeout=TIMEOUT)[0]
    return proc.returncode, output


def prefix() -> str:
    return f'/rec{os.getpid()}_{time.monotonic_ns() % 10**6}'


def test_every_topic_recorded_without_loss_and_decodable_then_sigint(spawn, tmp_path):
    topics = prefix()
    session = tmp_path / 'session.yaml'
    session.write_text('session:\n  name: recorder test\n  gait: {frequency: 0.5}\n')
    output = tmp_path / 'run' / 'session.mcap'
    rec = recorder(
        spawn,
        f'output:={output}',
        f'session_file:={session}',
        f'robot_config:={ROBOT}',
        'chunk_size:=65536',
        'diagnostics_period:=0.2',
    )
    peer = spawn(sys.executable, PEER, topics, 3.0, 1.5)
    sent = sent_counts(peer)
    time.sleep(0.5)  # the last messages reach the recorder
    code, log = stop(rec, signal.SIGINT)
    assert code == 0, log
    assert sent[f'{topics}/state'] >= 200 and sent[f'{topics}/late'] >= 20  # it did publish

    with open(output, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert reader.get_header().profile == 'ros2'
        metadata = {m.name: m.metadata for m in reader.iter_metadata()}
        entries = list(reader.iter_decoded_messages())
    assert summary is not None and summary.statistics.message_count == len(entries)
    assert all(c.compression == 'zstd' and c.message_index_offsets for c in summary.chunk_indexes)
    assert all(decoded is not None for *_, decoded in entries)  # every topic, any type
    by_topic: dict[str, list] = {}
    for schema, channel, message, decoded in entries:
        by_topic.setdefault(channel.topic, []).append((schema, channel, message, decoded))
    for name, type_name in TYPES.items():
        got = by_topic[f'{topics}/{name}']
        assert len(got) == sent[f'{topics}/{name}'], name  # nothing lost
        schema, channel = got[0][0], got[0][1]
        assert (schema.name, schema.encoding) == (type_name, 'ros2msg')
        assert schema.data.decode() == MessageDefinitions().get(type_name).text
        assert (
            parse_offered_qos(channel.metadata['offered_qos_profiles'])[0]['reliability']
            == 'reliable'
        )
    state = by_topic[f'{topics}/state']
    assert [d.frame_number for *_, d in state] == list(range(len(state)))  # in order
    assert [d.body_pose.x for *_, d in state][:3] == [0.0, 1e-3, 2e-3]
    assert [len(d.links) for *_, d in state] == [5] * len(state)
    assert [m.publish_time for _, _, m, _ in state] == [
        (1000 + i // 100) * 10**9 + (i % 100) * 10**7 for i in range(len(state))
    ]
    assert [d.cycle for *_, d in by_topic[f'{topics}/setpoints']] == list(
        range(sent[f'{topics}/setpoints'])
    )
    late = by_topic[f'{topics}/late']
    assert [d.x for *_, d in late] == [float(i) for i in range(len(late))]
    assert all(0 <= m.log_time - m.publish_time < 10**9 for _, _, m, _ in late)  # send time
    assert metadata['session'] == {'path': str(session), 'yaml': session.read_text()}
    assert metadata['robot']['yaml'] == ROBOT.read_text()

    assert f'recording {topics}/late [swimmer_msgs/msg/LinkPose]' in log
    for name in TYPES:
        n = sent[f'{topics}/{name}']
        assert f'{topics}/{name}: received {n}, written {n}' in log
    last_report = [
        d for *_, d in by_topic['/diagnostics'] if any(s.name == '/recorder' for s in d.status)
    ][-1]
    values = {s.name: {v.key: int(v.value) for v in s.values} for s in last_report.status}
    assert (
        values[f'/recorder: {topics}/state']['received']
        == values[f'/recorder: {topics}/state']['written']
        > 0
    )
    assert values['/recorder']['dropped'] == 0


def test_sigkill_leaves_a_file_recover_reads_up_to_its_last_chunk(spawn, tmp_path):
    topics = prefix()
    output = tmp_path / 'killed.mcap'
    chunk_size = 16 * 1024
    rec = recorder(
        spawn,
        f'output:={output}',
        f'chunk_size:={chunk_size}',
        'chunk_duration:=60.0',
        f"topics:=['{topics}/state', '{topics}/setpoints']",
    )
    peer = spawn(sys.executable, PEER, topics, 2.0)
    sent = sent_counts(peer)
    time.sleep(0.5)
    code, _ = stop(rec, signal.SIGKILL)
    assert code == -signal.SIGKILL
    assert output.read_bytes()[-len(MAGIC) :] != MAGIC  # no footer: really cut
    recovered = recover(output)
    # The open chunk is lost: at most chunk_size bytes of records, each over 200 bytes.
    assert sum(sent.values()) - chunk_size // 200 <= len(recovered) <= sum(sent.values())
    frames = [m.data for _, c, m in recovered if c.topic == f'{topics}/state']
    columns = read_topics(output)  # the reader falls back to recovery by itself
    assert len(columns[f'{topics}/state']['frame_number']) == len(frames)
    assert columns[f'{topics}/state']['frame_number'].tolist() == list(range(len(frames)))
    assert columns[f'{topics}/setpoints']['cycle'].tolist() == list(
        range(len(columns[f'{topics}/setpoints']['cycle']))
    )
    assert not Recording(output).complete
    # Repaired in place by the command: a complete, indexed file third-party readers open.
    repair = subprocess.run(
        [sys.executable, '-m', 'swimmer_bringup.recover', str(output)],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert repair.returncode == 0, repair.stderr
    assert f'{len(recovered)} messages, indexed' in repair.stdout
    assert output.with_name(output.name + '.damaged').stat().st_size > 0  # the original kept
    with open(output, 'rb') as stream:
        reader = make_reader(stream)  # mcap's seeking reader: summary and chunk indexes
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(recovered) and summary.chunk_indexes
        assert sum(1 for _ in reader.iter_messages()) == len(recovered)
    with RosbagsReader(output) as bag:
        data = [raw for c, _, raw in bag.messages() if c.topic == f'{topics}/state']
    assert data == frames  # the same bytes, in the same order
    again = subprocess.run(
        [sys.executable, '-m', 'swimmer_bringup.recover', str(output)],
        capture_output=True,
        text=True,
        timeout=TIMEOUT,
    )
    assert again.returncode == 0 and 'left alone' in again.stdout


def test_recorder_adapts_to_a_best_effort_publisher_joining_late(spawn, tmp_path):
    import rclpy
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from swimmer_msgs.msg import LinkPose

    topic = f'{prefix()}/mixed'
    output = tmp_path / 'mixed.mcap'
    context = rclpy.Context()
    rclpy.init(context=context)
    node = Node('qos_peer', context=context)
    try:
        reliable = node.create_publisher(LinkPose, topic, QoSProfile(depth=100))
        rec = recorder(spawn, f'output:={output}', f"topics:=['{topic}']")
        wait = time.monotonic() + TIMEOUT
        while reliable.get_subscription_count() == 0:
            assert time.monotonic() < wait, 'the recorder never subscribed'
            time.sleep(0.05)
        for i in range(50):
            reliable.publish(LinkPose(x=float(i)))
            time.sleep(0.005)
        best_effort = node.create_publisher(
            LinkPose, topic, QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT)
        )
        while best_effort.get_subscription_count() == 0:  # re-joined best-effort
            assert time.monotonic() < wait, 'the recorder never matched the best-effort one'
            time.sleep(0.05)
        time.sleep(0.5)  # both publishers matched by the new subscription
        for i in range(50):
            reliable.publish(LinkPose(x=100.0 + i))
            best_effort.publish(LinkPose(x=1000.0 + i))
            time.sleep(0.005)
        time.sleep(0.5)
        code, log = stop(rec, signal.SIGINT)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
    assert code == 0, log
    assert 'a best-effort publisher joined' in log
    xs = read_topics(output)[topic]['x'].tolist()
    assert [x for x in xs if x >= 1000] == [1000.0 + i for i in range(50)]  # loopback: no loss
    assert [x for x in xs if 100 <= x < 1000] == [100.0 + i for i in range(50)]


def test_sigterm_completes_every_part_of_a_split_recording(spawn, tmp_path):
    topics = prefix()
    output = tmp_path / 'split.mcap'
    rec = recorder(
        spawn,
        f'output:={output}',
        'chunk_size:=4096',
        'split_size_mb:=0.02',
        'compression:=none',
        f"topics:=['{topics}/state', '{topics}/setpoints']",
    )
    peer = spawn(sys.executable, PEER, topics, 2.0)
    sent = sent_counts(peer)
    time.sleep(0.5)
    code, log = stop(rec, signal.SIGTERM)
    assert code == 0, log
    files = recording_files(output)
    assert len(files) >= 3 and not output.exists()
    counts: dict[str, int] = {}
    for file in files:
        with open(file, 'rb') as stream:
            summary = make_reader(stream).get_summary()
        assert summary is not None
        for channel_id, count in summary.statistics.channel_message_counts.items():
            topic = summary.channels[channel_id].topic
            counts[topic] = counts.get(topic, 0) + count
    assert counts == sent
    frames = read_topics(output)[f'{topics}/state']['frame_number'].tolist()
    assert frames == list(range(sent[f'{topics}/state']))


@pytest.mark.parametrize(
    'params, reason',
    [
        (('session_file:=/nonexistent/session.yaml',), 'cannot read /nonexistent/session.yaml'),
        (('compression:=brotli',), "compression 'brotli'"),
        (('output:={existing}',), 'refusing to overwrite'),
    ],
)
def test_bad_configuration_is_refused_in_one_line(spawn, tmp_path, params, reason):
    existing = tmp_path / 'existing.mcap'
    existing.write_bytes(b'keep me')
    code, output = stop(recorder(spawn, *(p.format(existing=existing) for p in params)))
    assert code == 1
    assert reason in output and 'Traceback' not in output, output
    assert existing.read_bytes() == b'keep me'


def test_help_lists_the_parameters():
    result = subprocess.run([*RECORDER, '--help'], capture_output=True, text=True, timeout=TIMEOUT)
    assert result.returncode == 0
    for name in (
        'output',
        'topics',
        'session_file',
        'robot_config',
        'chunk_size',
        'chunk_duration',
        'split_size_mb',
        'split_duration',
        'compression',
    ):
        assert f'  {name} (default' in result.stdout


def test_a_standalone_recorder_takes_the_configs_from_the_running_nodes(spawn, tmp_path):
    from swimmer_model.analysis.run import recorded_swimmer as _swimmer

    model = spawn(
        sys.executable,
        '-m',
        'swimmer_model.nodes.model',
        '--ros-args',
        '-p',
        f'robot_config:={ROBOT}',
        '-p',
        'outline_rate:=0.0',
    )
    assert any('ready' in line for line in model.stdout), 'the model node did not start'
    output = tmp_path / 'standalone.mcap'
    rec = recorder(spawn, f'output:={output}', 'config_wait:=10.0')
    started = []
    for line in rec.stdout:
        started.append(line)
        if 'recording to' in line:
            break
    code, log = stop(rec, signal.SIGINT)
    log = ''.join(started) + log
    assert code == 0, log
    metadata = Recording(output).metadata
    assert metadata['robot']['path'] == str(ROBOT)
    assert 'servos' not in metadata and 'session' not in metadata  # no such node running
    assert _swimmer(metadata, None, output).n_links == 5  # what the report reads
