"""The offline reader: per-topic columns, CSV and its command line, recovery of cut files."""

import csv
import math
import subprocess
import sys

import numpy as np
import pytest
from mcap.reader import make_reader
from rclpy.serialization import serialize_message
from swimmer_msgs.msg import LinkPose, SwimmerState

from swimmer_model.recording.message_schemas import MessageDefinitions
from swimmer_model.recording.reader import Recording, RecordingError, read_topics, recover
from swimmer_model.recording.writer import RecordingWriter, WriterOptions

MS = 1_000_000
T0 = 1_700_000_000_000_000_000
COUNT = 120


def state(i: int) -> SwimmerState:
    """Message i: a ragged joint_angles (i % 3 entries) and a string."""
    message = SwimmerState(
        frame_number=10 * i,
        valid=i % 2 == 1,
        joint_angles=[i + 0.25 * k for k in range(i % 3)],
        links=[LinkPose(x=-0.5 * i, yaw=0.1)],
    )
    message.header.frame_id = f'f{i}'
    message.body_pose.x = 0.001 * i
    return message


@pytest.fixture
def recording(tmp_path):
    """COUNT states on /s, 10 ms apart, and a topic without a schema; small chunks."""
    path = tmp_path / 'r.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=2048), {'robot': {'yaml': 'robot: {}'}})
    definitions = MessageDefinitions()
    channel = writer.add_topic('/s', definitions.get('swimmer_msgs/msg/SwimmerState'))
    opaque = writer.add_topic('/opaque', definitions.get_or_empty('no_pkg/msg/Opaque'))
    writer.write(opaque, T0 - MS, T0, b'\x00\x01\x00\x00rawbytes')
    for i in range(COUNT):
        writer.write(channel, T0 + i * 10 * MS, T0 + i, serialize_message(state(i)))
    writer.close()
    return path


def test_columns_of_every_leaf_field_with_ragged_arrays_padded(recording):
    columns = read_topics(recording)['/s']
    assert list(columns)[:7] == [
        'log_time',
        'publish_time',
        'header.stamp.sec',
        'header.stamp.nanosec',
        'header.frame_id',
        'frame_number',
        'valid',
    ]
    assert columns['log_time'].tolist() == [T0 + i * 10 * MS for i in range(COUNT)]
    assert columns['publish_time'].tolist() == [T0 + i for i in range(COUNT)]
    assert columns['frame_number'].tolist() == [10 * i for i in range(COUNT)]
    assert columns['valid'].tolist() == [i % 2 == 1 for i in range(COUNT)]
    assert np.array_equal(columns['body_pose.x'], [0.001 * i for i in range(COUNT)])
    assert columns['header.frame_id'].tolist() == [f'f{i}' for i in range(COUNT)]
    for k in range(2):  # joint_angles[k] exists where i % 3 > k, NaN elsewhere
        expected = [i + 0.25 * k if i % 3 > k else math.nan for i in range(COUNT)]
        assert np.array_equal(columns[f'joint_angles[{k}]'], expected, equal_nan=True)
    names = list(columns)  # field order, though joint_angles[1] first appears in row 2
    assert (
        names.index('body_velocity.angular.z')
        < names.index('joint_angles[0]')
        < (names.index('joint_angles[1]'))
        < names.index('links[0].x')
    )
    assert columns['links[0].x'].tolist() == [-0.5 * i for i in range(COUNT)]


def test_topics_without_a_schema_are_left_out_unless_asked_for(recording):
    assert set(read_topics(recording)) == {'/s'}
    assert set(read_topics(recording, ['/s'])) == {'/s'}
    with pytest.raises(RecordingError, match='/opaque'):
        read_topics(recording, ['/opaque'])
    with pytest.raises(RecordingError, match='/nothing'):
        read_topics(recording, ['/nothing'])
    topics = Recording(recording).topics
    assert (topics['/s'].message_count, topics['/opaque'].message_count) == (COUNT, 1)
    assert topics['/s'].type_name == 'swimmer_msgs/msg/SwimmerState'
    assert topics['/opaque'].schema_encoding == ''


def reader_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, '-m', 'swimmer_model.recording.reader', *map(str, args)],
        capture_output=True,
        text=True,
        timeout=60,
    )


def test_csv_command_writes_exact_values(recording, tmp_path):
    result = reader_cli(recording, '--csv', tmp_path / 'csv', '--topics', '/s')
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == [str(tmp_path / 'csv' / 's.csv')]
    with open(tmp_path / 'csv' / 's.csv', newline='') as stream:
        rows = list(csv.DictReader(stream))
    columns = read_topics(recording)['/s']
    assert len(rows) == COUNT and list(rows[0]) == list(columns)
    assert [int(r['log_time']) for r in rows] == columns['log_time'].tolist()
    assert [float(r['body_pose.x']) for r in rows] == columns['body_pose.x'].tolist()
    assert [r['joint_angles[1]'] for r in rows[:3]] == ['', '', repr(2.25)]
    assert [r['valid'] for r in rows[:2]] == ['False', 'True']


def test_summary_command_and_one_line_errors(recording, tmp_path):
    result = reader_cli(recording)
    assert result.returncode == 0, result.stderr
    line = next(line for line in result.stdout.splitlines() if line.strip().startswith('/s '))
    assert line.split()[1:4] == ['swimmer_msgs/msg/SwimmerState', str(COUNT), '100.00']
    assert 'metadata: robot' in result.stdout
    result = reader_cli(recording, '--csv', tmp_path / 'all')
    assert result.returncode == 0 and '/opaque: no ros2msg schema' in result.stderr
    (tmp_path / 'text.mcap').write_text('not an mcap file at all')
    for args, reason in (
        ((tmp_path / 'absent.mcap',), 'no such recording'),
        ((tmp_path / 'text.mcap',), 'not an MCAP file'),
        ((recording, '--csv', tmp_path / 'x', '--topics', '/nope'), '/nope'),
    ):
        result = reader_cli(*args)
        assert result.returncode == 1
        assert len(result.stderr.splitlines()) == 1 and reason in result.stderr, result.stderr


def test_recover_keeps_exactly_the_complete_chunks_of_a_cut_file(recording, tmp_path):
    data = recording.read_bytes()
    with open(recording, 'rb') as stream:
        reader = make_reader(stream)
        chunks = sorted(reader.get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)
        log_times = [m.log_time for _, _, m in reader.iter_messages(log_time_order=False)]
    assert len(chunks) >= 5
    ends = [c.chunk_start_offset + c.chunk_length for c in chunks]
    cuts = {
        ends[0] - 1,
        ends[0],
        ends[1] + 5,
        (ends[2] + ends[3]) // 2,
        ends[-1] - 1,
        len(data) - 10,
    }
    for cut in sorted(cuts):
        (tmp_path / 'cut.mcap').write_bytes(data[:cut])
        complete = [c for c, end in zip(chunks, ends, strict=True) if end <= cut]
        expected = sum(
            len([t for t in log_times if c.message_start_time <= t <= c.message_end_time])
            for c in complete
        )
        recovered = recover(tmp_path / 'cut.mcap')
        assert len(recovered) == expected, cut
        assert [m.log_time for _, _, m in recovered] == log_times[:expected]
    cut = Recording(tmp_path / 'cut.mcap')  # the last cut: only the summary missing
    assert not cut.complete and cut.topics['/s'].message_count == COUNT
    assert cut.metadata == {'robot': {'yaml': 'robot: {}'}}
    assert read_topics(cut)['/s']['frame_number'].tolist() == [10 * i for i in range(COUNT)]
    with pytest.raises(RecordingError, match='not an MCAP file'):
        recover(__file__)
    with pytest.raises(RecordingError, match='No such file'):
        recover(tmp_path / 'absent.mcap')


@pytest.mark.parametrize('compression', ['zstd', 'lz4', 'none'])
def test_file_order_reads_what_mcaps_own_reader_reads(tmp_path, compression):
    path = tmp_path / 'f.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=1500, compression=compression))
    definitions = MessageDefinitions()
    states = writer.add_topic('/s', definitions.get('swimmer_msgs/msg/SwimmerState'))
    opaque = writer.add_topic('/opaque', definitions.get_or_empty('no_pkg/msg/Opaque'))
    for i in range(COUNT):
        writer.write(states, T0 + i * 10 * MS, T0 + i, serialize_message(state(i)))
        if i % 7 == 0:  # a chunk of one topic only, now and then
            writer.write(opaque, T0 + i * 10 * MS + 1, T0, bytes(range(i % 256)))
    writer.close()

    def seen(entries) -> list[tuple]:
        return [
            (c.topic, s.name if s else '', m.sequence, m.log_time, m.publish_time, bytes(m.data))
            for s, c, m in entries
        ]

    with open(path, 'rb') as stream:
        reader = make_reader(stream)
        assert len(reader.get_summary().chunk_indexes) >= 10
        theirs = seen(reader.iter_messages(log_time_order=False))
        only_states = seen(reader.iter_messages(topics=['/s'], log_time_order=False))
        late = seen(reader.iter_messages(start_time=T0 + 600 * MS, log_time_order=False))
    recording = Recording(path)
    assert seen(recording.messages(in_order=False)) == theirs
    assert seen(recording.messages(['/s'], in_order=False)) == only_states
    assert len(only_states) == COUNT
    assert seen(recording.messages(start_time=T0 + 600 * MS, in_order=False)) == late
    # A chunk that fails its CRC is a one-line error, not wrong messages.
    data = bytearray(path.read_bytes())
    with open(path, 'rb') as stream:
        chunk = sorted(
            make_reader(stream).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset
        )[3]
    data[chunk.chunk_start_offset + chunk.chunk_length - 20] ^= 0xFF
    (tmp_path / 'bad.mcap').write_bytes(bytes(data))
    with pytest.raises(RecordingError, match='unreadable'):
        list(Recording(tmp_path / 'bad.mcap').messages(in_order=False))
