"""What a replay plays, chosen from a recording written here: topics, remaps, QoS, start,
refusals. No DDS."""

import pytest

from swimmer_bringup.recording.replay_plan import PlanError, plan, remapping
from swimmer_model.recording.message_schemas import ROS2MSG, MessageDefinition
from swimmer_model.recording.reader import Recording
from swimmer_model.recording.writer import RecordingWriter, WriterOptions

T0 = 1_700_000_000_000_000_000
MS = 1_000_000
POINT = MessageDefinition('test_msgs/msg/Point', ROS2MSG, 'float64 x\n')
CLOCK = MessageDefinition('rosgraph_msgs/msg/Clock', ROS2MSG, 'builtin_interfaces/Time clock\n')
RELIABLE = '- {history: keep_last, depth: 10, reliability: reliable, durability: volatile}\n'
LATCHED = '- {reliability: reliable, durability: transient_local}\n'
MIXED = RELIABLE + '- {reliability: best_effort, durability: volatile}\n'


def write(path, close: bool = True, unknown: bool = False) -> Recording:
    writer = RecordingWriter(path, WriterOptions(chunk_size=1024))
    channels = {
        '/a': writer.add_topic('/a', POINT, RELIABLE),
        '/walls': writer.add_topic('/walls', POINT, LATCHED),
        '/mixed': writer.add_topic('/mixed', POINT, MIXED),
        '/clock': writer.add_topic('/clock', CLOCK, RELIABLE),
    }
    if unknown:
        channels['/x'] = writer.add_topic('/x', MessageDefinition('no_pkg/msg/Thing', '', ''))
    for i in range(100):
        for topic, channel in channels.items():
            writer.write(channel, T0 + i * 10 * MS, T0, f'{topic} {i}'.encode())
    if close:
        writer.close()
    return Recording(path)


def resolve(type_name: str) -> type:
    if type_name.startswith('no_pkg/') or not type_name:
        raise ImportError(type_name)
    return type(type_name.split('/')[-1], (), {})


class Lines(list):
    """A logger that keeps (level, text) lines."""

    def info(self, text: str) -> None:
        self.append(('info', text))

    def warning(self, text: str) -> None:
        self.append(('warning', text))


def make(recording, *, topics=('',), remap=('',), offset=0.0, own_clock=True, logged=None):
    p = {
        'file': 'rec.mcap',
        'topics': topics,
        'remap': remap,
        'start_offset': offset,
        'clock_frequency': 100.0 if own_clock else 0.0,
    }
    return plan(recording, p, Lines() if logged is None else logged, resolve)


def test_every_topic_with_its_recorded_qos_and_our_own_clock(tmp_path):
    logged = Lines()
    chosen = make(write(tmp_path / 'r.mcap'), logged=logged)
    assert [(o.topic, o.name, o.reliability, o.durability) for o in chosen.outputs] == [
        ('/a', '/a', 'reliable', 'volatile'),
        ('/mixed', '/mixed', 'best_effort', 'volatile'),
        ('/walls', '/walls', 'reliable', 'transient_local'),
    ]
    assert chosen.outputs[0].msg_type.__name__ == 'Point'
    assert chosen.outputs[0].type_name == 'test_msgs/msg/Point'
    assert logged == [('info', 'not replaying the recorded /clock: publishing our own')]
    assert chosen.start_time == T0
    with_clock = make(write(tmp_path / 'c.mcap'), own_clock=False)
    assert '/clock' in [o.topic for o in with_clock.outputs]


def test_a_filter_a_remap_and_a_start_offset(tmp_path):
    recording = write(tmp_path / 'r.mcap')
    chosen = make(recording, topics=['/a'], remap=['/a:=/copy', ''], offset=0.5)
    assert [(o.topic, o.name) for o in chosen.outputs] == [('/a', '/copy')]
    assert chosen.start_time == T0 + 500 * MS
    items = list(chosen.messages(recording))
    assert [data for _, _, data in items] == [f'/a {i}'.encode() for i in range(50, 100)]
    assert items[0][:2] == (('/a', T0 + 500 * MS), T0 + 500 * MS)  # (key, log time)


def test_a_killed_recording_is_played_with_a_warning(tmp_path):
    logged = Lines()
    make(write(tmp_path / 'k.mcap', close=False), logged=logged)
    assert (
        'warning',
        'rec.mcap: no summary (the recorder was killed?): replaying its complete chunks',
    ) in logged


@pytest.mark.parametrize(
    'kwargs, reason',
    [
        ({'topics': ['/a', '/nope']}, 'not in the recording: /nope'),
        ({'topics': ['/clock']}, 'no topics to replay'),
        ({'remap': ['/a=/b']}, "remap: '/a=/b' is not FROM:=TO"),
        ({'remap': [':=/b']}, 'is not FROM:=TO'),
    ],
)
def test_what_cannot_be_played_is_refused_in_one_line(tmp_path, kwargs, reason):
    with pytest.raises(PlanError, match=reason.replace('[', r'\[')):
        make(write(tmp_path / 'r.mcap'), **kwargs)


def test_types_not_installed_are_named_and_an_empty_recording_refused(tmp_path):
    with pytest.raises(PlanError) as refused:
        make(write(tmp_path / 'u.mcap', unknown=True))
    assert str(refused.value) == (
        'message types not installed: /x [no_pkg/msg/Thing] (leave them out with topics:=[...])'
    )
    empty = tmp_path / 'empty.mcap'
    writer = RecordingWriter(empty)
    writer.add_topic('/a', POINT)
    writer.close()
    with pytest.raises(PlanError, match='rec.mcap: no messages'):
        make(Recording(empty))


def test_remapping_pairs():
    assert remapping(['/a:=/b', '', '/c:=/d/e']) == {'/a': '/b', '/c': '/d/e'}


def test_the_replay_parameters_names_defaults_and_ranges():
    from swimmer_bringup.recording.replay_parameters import ReplayParams
    from swimmer_model.ros.params import param_specs

    specs = {s.name: (s.default, s.low, s.high, s.read_only) for s in param_specs(ReplayParams)}
    assert specs == {
        'file': ('', None, None, True),
        'rate': (1.0, 0.01, 1000.0, True),
        'loop': (False, None, None, True),
        'start_offset': (0.0, 0.0, 1e9, True),
        'topics': ([''], None, None, True),
        'remap': ([''], None, None, True),
        'clock_frequency': (100.0, 0.0, 10000.0, True),
        'wait_for_subscribers': (0, 0, 1000, True),
        'delay': (0.0, 0.0, 3600.0, True),
        'qos_depth': (1000, 1, 100000, True),
        'foxglove': (False, None, None, True),
        'foxglove_port': (8765, 0, 65535, True),
    }
