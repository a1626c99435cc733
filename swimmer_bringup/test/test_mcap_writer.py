"""The ros2-profile writer: chunks, indexes, compression, split parts, crash safety, errors."""

import errno
import threading

import pytest
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.serialization import serialize_message
from swimmer_msgs.msg import JointSetpoints, SwimmerState

from swimmer_model.recording.files import part_path
from swimmer_model.recording.message_schemas import MessageDefinitions
from swimmer_model.recording.reader import recording_files, recover
from swimmer_model.recording.writer import BackgroundWriter, RecordingWriter, WriterOptions

MS = 1_000_000
T0 = 1_700_000_000_000_000_000
METADATA = {'session': {'path': '/x/session.yaml', 'yaml': 'session: {name: t}\n'}}
QOS = '- reliability: reliable\n  durability: volatile\n'


def state(i: int) -> bytes:
    return serialize_message(SwimmerState(frame_number=i, joint_angles=[0.1 * i] * 4))


def setpoint(i: int) -> bytes:
    return serialize_message(JointSetpoints(cycle=i, position=[0.01 * i] * 4))


def fill(writer: RecordingWriter, count: int, spacing: int = 10 * MS) -> list[tuple]:
    """count messages on two topics (every third a setpoint), spacing ns apart."""
    definitions = MessageDefinitions()
    channels = (
        writer.add_topic('/s', definitions.get('swimmer_msgs/msg/SwimmerState'), QOS),
        writer.add_topic('/j', definitions.get('swimmer_msgs/msg/JointSetpoints'), QOS),
    )
    written = []
    for i in range(count):
        channel, data = (channels[1], setpoint(i)) if i % 3 == 0 else (channels[0], state(i))
        writer.write(channel, T0 + i * spacing, T0 + i * spacing - MS, data)
        written.append((channel, T0 + i * spacing, data))
    return written


def read(path):
    with open(path, 'rb') as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        decoded = [
            (c.topic, m.log_time, m.publish_time, m.sequence, m.data, d)
            for _, c, m, d in reader.iter_decoded_messages(log_time_order=False)
        ]
        return (
            reader.get_header(),
            summary,
            decoded,
            {m.name: m.metadata for m in reader.iter_metadata()},
        )


def test_a_complete_chunked_indexed_zstd_file_of_the_ros2_profile(tmp_path):
    path = tmp_path / 'run' / 'session.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=16 * 1024), METADATA)
    written = fill(writer, 600)
    writer.close()
    header, summary, decoded, metadata = read(path)
    assert writer.paths == [path]
    assert (header.profile, metadata) == ('ros2', METADATA)
    assert summary.statistics.message_count == len(decoded) == 600
    assert dict(summary.statistics.channel_message_counts) == {1: 400, 2: 200}
    assert [(d[1], d[4]) for d in decoded] == [(w[1], w[2]) for w in written]
    assert [d[5].frame_number for d in decoded if d[0] == '/s'] == [i for i in range(600) if i % 3]
    assert [d[3] for d in decoded if d[0] == '/j'] == list(range(200))  # per-channel sequence
    assert all(d[2] == d[1] - MS for d in decoded)
    total = sum(len(w[2]) + 31 for w in written)
    assert len(summary.chunk_indexes) == pytest.approx(total / (16 * 1024), abs=1)
    assert all(
        c.compression == 'zstd'
        and c.compressed_size < c.uncompressed_size
        and set(c.message_index_offsets) <= {1, 2}
        and c.message_index_offsets
        for c in summary.chunk_indexes
    )
    schemas = {s.name: s for s in summary.schemas.values()}
    assert schemas['swimmer_msgs/msg/SwimmerState'].encoding == 'ros2msg'
    assert all(
        c.message_encoding == 'cdr' and c.metadata == {'offered_qos_profiles': QOS}
        for c in summary.channels.values()
    )


@pytest.mark.parametrize('compression', ['lz4', 'none'])
def test_other_compressions(tmp_path, compression):
    path = tmp_path / 'r.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=4096, compression=compression))
    fill(writer, 50)
    writer.close()
    _, summary, decoded, _ = read(path)
    assert len(decoded) == 50
    assert {c.compression for c in summary.chunk_indexes} == {
        '' if compression == 'none' else compression
    }


def test_chunks_close_by_time_and_a_kill_loses_only_the_open_chunk(tmp_path):
    """Nothing is finished: what is on disk is what a SIGKILL would leave."""
    path = tmp_path / 'killed.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=2**20, chunk_duration=100 * MS))
    written = fill(writer, 95)  # 10 ms apart: a chunk per 100 ms of log time
    assert [m.log_time for _, _, m in recover(path)] == [w[1] for w in written[:90]]
    writer.poll(T0 + 94 * 10 * MS + 50 * MS)  # not yet 100 ms since the chunk opened
    assert len(recover(path)) == 90
    writer.poll(T0 + 90 * 10 * MS + 100 * MS)  # now it is: the idle chunk is closed
    recovered = recover(path)
    assert [(c.topic, m.data) for _, c, m in recovered] == [
        ('/j' if w[0] == 2 else '/s', w[2]) for w in written
    ]
    assert recovered[0][0].name == 'swimmer_msgs/msg/JointSetpoints'
    with open(path, 'rb') as stream, pytest.raises(McapError):  # no footer to find
        make_reader(stream).get_summary()


@pytest.mark.parametrize(
    'options',
    [
        WriterOptions(chunk_size=4096, split_size=20_000, compression='none'),
        WriterOptions(chunk_size=4096, split_duration=700 * MS),
    ],
)
def test_split_parts_are_each_complete_and_together_the_recording(tmp_path, options):
    output = tmp_path / 'session.mcap'
    writer = RecordingWriter(output, options, METADATA)
    written = fill(writer, 300)
    writer.close()
    files = recording_files(output)
    assert files == writer.paths == [part_path(output, i) for i in range(len(files))]
    assert not output.exists() and len(files) >= 3
    merged = []
    for file in files:
        _, summary, decoded, metadata = read(file)
        assert summary.statistics.message_count == len(decoded) > 0
        assert metadata == METADATA
        assert {c.id: c.topic for c in summary.channels.values()} == {1: '/s', 2: '/j'}
        if options.split_duration:
            assert decoded[-1][1] - decoded[0][1] < options.split_duration
        if options.split_size:
            assert file.stat().st_size < options.split_size + 2 * options.chunk_size
        merged += decoded
    assert [(d[1], d[4]) for d in merged] == [(w[1], w[2]) for w in written]
    assert [d[3] for d in merged if d[0] == '/s'] == list(range(200))  # sequence continues


def test_existing_files_are_never_overwritten(tmp_path):
    path = tmp_path / 'session.mcap'
    path.write_bytes(b'precious')
    with pytest.raises(FileExistsError):
        RecordingWriter(path)
    part_path(path, 0).write_bytes(b'precious too')
    with pytest.raises(FileExistsError):
        RecordingWriter(tmp_path / 'session.mcap', WriterOptions(split_size=10_000))
    assert path.read_bytes() == b'precious'
    assert part_path(path, 0).read_bytes() == b'precious too'
    with pytest.raises(ValueError, match='brotli'):
        WriterOptions(compression='brotli')


def test_background_writer_keeps_everything_put_from_another_thread(tmp_path):
    path = tmp_path / 'bg.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=8192))
    background = BackgroundWriter(writer)
    definition = MessageDefinitions().get('swimmer_msgs/msg/SwimmerState')
    channel = background.add_topic('/s', definition)
    data = state(1)
    producer = threading.Thread(
        target=lambda: [background.put(channel, T0 + i, T0 + i, data) for i in range(5000)]
    )
    producer.start()
    producer.join()
    background.close()
    assert background.written[channel] == 5000 and not background.dropped
    _, summary, decoded, _ = read(path)
    assert summary.statistics.message_count == 5000
    assert [d[1] for d in decoded] == [T0 + i for i in range(5000)]


class FullDisk:
    """A writer whose disk fills up after `room` messages."""

    def __init__(self, room: int) -> None:
        self.room = room
        self.message_counts = {1: 0}
        self.paths = []
        self.closed = False

    def write(self, channel_id, log_time, publish_time, data) -> None:
        if self.message_counts[channel_id] == self.room:
            raise OSError(errno.ENOSPC, 'No space left on device', '/full/session.mcap')
        self.message_counts[channel_id] += 1

    def poll(self, now) -> None:
        pass

    def close(self) -> None:
        self.closed = True


def test_a_write_error_stops_writing_and_counts_every_message_dropped():
    disk = FullDisk(room=30)
    background = BackgroundWriter(disk)
    for i in range(100):
        background.put(1, i, i, b'x')
    background.close()
    assert background.written[1] == 30 and background.dropped[1] == 70
    assert background.error == '/full/session.mcap: No space left on device'
    assert not disk.closed  # a failed file is left as it is, not finished over the error
