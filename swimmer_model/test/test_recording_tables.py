"""The pandas view of a recording, against values written with the writer.

The CDR bytes are built by hand here (XCDR1, little endian) from known values, so the
expected table does not come from the reader's own decoding, nor from rclpy.
"""

import math
import struct

import numpy as np
import pytest

from swimmer_model.recording.message_schemas import ROS2MSG, MessageDefinition
from swimmer_model.recording.reader import RecordingError
from swimmer_model.recording.tables import topic_frame, topic_frames
from swimmer_model.recording.writer import RecordingWriter, WriterOptions

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
SAMPLE = MessageDefinition(
    'test_msgs/msg/Sample', ROS2MSG, 'float64 x\nint32 n\nfloat64[] v\nstring name\n'
)
POINT = MessageDefinition('test_msgs/msg/Point', ROS2MSG, 'float64 x\nfloat64 y\n')


def sample_cdr(x: float, n: int, v: list[float], name: str) -> bytes:
    """Sample as ROS 2 serializes it: offsets counted from the end of the 4-byte header."""
    body = struct.pack('<diI', x, n, len(v))  # 0: x, 8: n, 12: length of v
    body += bytes(-len(body) % 8) + struct.pack(f'<{len(v)}d', *v)
    text = name.encode() + b'\x00'
    body += bytes(-len(body) % 4) + struct.pack('<I', len(text)) + text
    return b'\x00\x01\x00\x00' + body + bytes(-len(body) % 4)


@pytest.fixture
def recording(tmp_path):
    path = tmp_path / 'tables.mcap'
    writer = RecordingWriter(path, WriterOptions(chunk_size=1024))
    samples = writer.add_topic('/sample', SAMPLE)
    points = writer.add_topic('/point', POINT)
    writer.add_topic('/quiet', POINT)  # never published
    writer.write(points, T0, T0 - 5 * MS, b'\x00\x01\x00\x00' + struct.pack('<dd', 1.5, -2.0))
    rows = [(0.25, 7, [1.0, 2.0], 'a'), (-1.0, -3, [3.0], 'bc'), (1e-9, 0, [], '')]
    for i, row in enumerate(rows):
        writer.write(samples, T0 + (i + 1) * 10 * MS, T0 + i * MS, sample_cdr(*row))
    writer.close()
    return path


def test_a_frame_per_topic_with_times_in_ns_and_s_and_fields_as_columns(recording):
    frame = topic_frame(recording, '/sample')
    assert list(frame.columns) == [
        'log_time_ns',
        'publish_time_ns',
        'x',
        'n',
        'v[0]',
        'v[1]',
        'name',
    ]
    assert frame.index.name == 't_s'
    # the recording's first message (on /point) is t = 0
    assert frame.index.tolist() == pytest.approx([0.01, 0.02, 0.03], abs=1e-12)
    assert frame['log_time_ns'].tolist() == [T0 + 10 * MS, T0 + 20 * MS, T0 + 30 * MS]
    assert frame['publish_time_ns'].tolist() == [T0, T0 + MS, T0 + 2 * MS]
    assert frame['log_time_ns'].dtype == np.int64
    assert frame['x'].tolist() == [0.25, -1.0, 1e-9]
    assert frame['n'].tolist() == [7, -3, 0]
    assert frame['v[0]'].tolist()[:2] == [1.0, 3.0] and math.isnan(frame['v[0]'].iloc[2])
    assert frame['v[1]'].tolist()[0] == 2.0 and frame['v[1]'].isna().tolist() == [
        False,
        True,
        True,
    ]
    assert frame['name'].tolist() == ['a', 'bc', '']


def test_every_topic_at_once_shares_the_time_axis(recording):
    frames = topic_frames(recording)
    assert sorted(frames) == ['/point', '/sample']  # /quiet has no messages
    point = frames['/point']
    assert point.index.tolist() == [0.0]
    assert (point['x'].tolist(), point['y'].tolist()) == ([1.5], [-2.0])
    assert point['publish_time_ns'].tolist() == [T0 - 5 * MS]


def test_a_topic_without_messages_has_no_rows_and_an_absent_one_is_refused(recording):
    quiet = topic_frame(recording, '/quiet')
    assert len(quiet) == 0 and list(quiet.columns) == ['log_time_ns', 'publish_time_ns']
    with pytest.raises(RecordingError, match='/absent'):
        topic_frame(recording, '/absent')
