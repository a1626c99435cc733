"""The recorder's topic bookkeeping, fed fake graph scans and a fake clock: no DDS.

Joins with rosbag2's adapted QoS, refusals, the best-effort re-join, the times a message
is recorded with, the counts, the /diagnostics values and the closing lines.
"""

import struct
from collections import Counter
from pathlib import Path
from types import SimpleNamespace

import pytest

from swimmer_bringup.recording.topic_book import Graph, Subscribe, TopicBook, qos_offer
from swimmer_model.recording.message_schemas import DefinitionNotFound, MessageDefinitions
from swimmer_model.supervisor_lines import DROPPED, RECORDING, statuses

RELIABLE = {'reliability': 'reliable', 'durability': 'volatile'}
BEST_EFFORT = {'reliability': 'best_effort', 'durability': 'volatile'}
LATCHED = {'reliability': 'reliable', 'durability': 'transient_local'}
MSGS = {
    'std_msgs/Header': 'builtin_interfaces/Time stamp\nstring frame_id\n',
    'builtin_interfaces/Time': 'int32 sec\nuint32 nanosec\n',
    'test_msgs/Stamped': 'std_msgs/Header header\nfloat64 x\n',
    'test_msgs/Plain': 'float64 x\n',
}


class FakeWriter:
    """What the book uses of a BackgroundWriter, without a thread or a file."""

    def __init__(self) -> None:
        self.topics: list[tuple[str, object, str]] = []
        self.put_messages: list[tuple[int, int, int, bytes]] = []
        self.written: Counter[int] = Counter()
        self.dropped: Counter[int] = Counter()
        self.queued = 0
        self.paths = [Path('run/session.mcap')]
        self.error: str | None = None
        self.closed = False

    def add_topic(self, topic: str, definition, offered_qos: str = '') -> int:
        self.topics.append((topic, definition, offered_qos))
        return len(self.topics)

    def put(self, channel_id: int, log_time: int, publish_time: int, data: bytes) -> None:
        self.put_messages.append((channel_id, log_time, publish_time, data))
        self.written[channel_id] += 1

    def close(self) -> None:
        self.closed = True


class FakeGraph:
    """A graph whose topics and publishers the test sets."""

    def __init__(self) -> None:
        self.types: dict[str, list[str]] = {}
        self.offers: dict[str, list[dict]] = {}

    def graph(self) -> Graph:
        return Graph(
            lambda: list(self.types.items()),
            lambda topic: self.offers.get(topic, []),
            lambda topic: len(self.offers.get(topic, [])),
        )


class Lines(list):
    """A logger that keeps (level, text) lines."""

    def debug(self, text: str) -> None:
        self.append(('debug', text))

    def info(self, text: str) -> None:
        self.append(('info', text))

    def warning(self, text: str) -> None:
        self.append(('warning', text))

    def error(self, text: str) -> None:
        self.append(('error', text))


def definitions(tmp_path: Path) -> MessageDefinitions:
    for name, text in MSGS.items():
        package, kind = name.split('/')
        (tmp_path / package / 'msg').mkdir(parents=True, exist_ok=True)
        (tmp_path / package / 'msg' / f'{kind}.msg').write_text(text)
    return MessageDefinitions(lambda package: tmp_path / package)


def installed(type_name: str) -> type:
    if type_name.startswith('missing_msgs/'):
        raise ImportError(type_name)
    return type(type_name.replace('/', '_'), (), {})


@pytest.fixture
def book(tmp_path):
    log = Lines()
    book = TopicBook(
        FakeWriter(),
        set(),
        lambda name: name.startswith('/_'),
        log,
        definitions(tmp_path),
        installed,
        now_ns=lambda: 42,
    )
    book.logged = log  # the lines it logged, for the test
    return book


def test_topics_joined_with_the_qos_every_publisher_offers(book):
    fake = FakeGraph()
    fake.types = {
        '/state': ['test_msgs/msg/Stamped'],
        '/tf_static': ['test_msgs/msg/Plain'],
        '/mixed': ['test_msgs/msg/Plain'],
        '/_hidden': ['test_msgs/msg/Plain'],
        '/nobody': ['test_msgs/msg/Plain'],  # no publisher yet: not joined
    }
    fake.offers = {
        '/state': [RELIABLE, RELIABLE],
        '/tf_static': [LATCHED],
        '/mixed': [LATCHED, BEST_EFFORT],
        '/_hidden': [RELIABLE],
    }
    orders = book.scan(fake.graph())
    assert [(o.topic, o.reliability, o.durability) for o in orders] == [
        ('/state', 'reliable', 'volatile'),
        ('/tf_static', 'reliable', 'transient_local'),  # latched only when all offer it
        ('/mixed', 'best_effort', 'volatile'),
    ]
    assert orders[0].msg_type.__name__ == 'test_msgs_msg_Stamped'
    assert book.logged[0] == (
        'info',
        'recording /state [test_msgs/msg/Stamped] (reliable, volatile)',
    )
    topic, definition, offered = book.writer.topics[0]
    assert topic == '/state' and definition.type_name == 'test_msgs/msg/Stamped'
    assert offered.count('reliability: reliable') == 2  # every publisher's offer
    assert book.scan(fake.graph()) == []  # joined once
    fake.offers['/nobody'] = [RELIABLE]
    assert [o.topic for o in book.scan(fake.graph())] == ['/nobody']


def test_only_the_wanted_topics_when_a_list_is_given(book):
    book.wanted = {'/_hidden', '/state'}
    fake = FakeGraph()
    fake.types = {name: ['test_msgs/msg/Plain'] for name in ('/_hidden', '/state', '/other')}
    fake.offers = {name: [RELIABLE] for name in fake.types}
    assert sorted(o.topic for o in book.scan(fake.graph())) == ['/_hidden', '/state']


def test_several_types_or_a_type_not_installed_are_refused_once(book):
    fake = FakeGraph()
    fake.types = {'/two': ['a/msg/A', 'b/msg/B'], '/absent': ['missing_msgs/msg/Thing']}
    fake.offers = {'/two': [RELIABLE], '/absent': [RELIABLE]}
    assert book.scan(fake.graph()) == []
    assert book.logged == [
        ('warning', 'not recording /two: it has several types (a/msg/A, b/msg/B)'),
        ('warning', 'not recording /absent: its type missing_msgs/msg/Thing is not installed here'),
    ]
    assert book.scan(fake.graph()) == [] and len(book.logged) == 2  # said once


def test_a_type_without_a_definition_is_recorded_without_a_schema(book):
    book.installed = lambda name: object
    fake = FakeGraph()
    fake.types, fake.offers = {'/x': ['nodef_msgs/msg/X']}, {'/x': [RELIABLE]}
    assert [o.topic for o in book.scan(fake.graph())] == ['/x']
    assert book.writer.topics[0][1].encoding == ''
    assert book.logged[0] == (
        'warning',
        '/x: no .msg definition of nodef_msgs/msg/X installed: recorded without a schema',
    )


def test_a_best_effort_publisher_joining_late_makes_it_rejoin_best_effort(book):
    fake = FakeGraph()
    fake.types, fake.offers = {'/mixed': ['test_msgs/msg/Plain']}, {'/mixed': [RELIABLE]}
    first = book.scan(fake.graph())
    assert [o.reliability for o in first] == ['reliable']
    assert book.scan(fake.graph()) == []  # one reliable publisher: nothing to change
    fake.offers['/mixed'] = [RELIABLE, RELIABLE]
    assert book.scan(fake.graph()) == []  # another reliable one
    fake.offers['/mixed'] = [RELIABLE, RELIABLE, BEST_EFFORT]
    assert book.scan(fake.graph()) == [
        Subscribe('/mixed', first[0].msg_type, 'best_effort', 'volatile')
    ]
    assert book.logged[-1] == (
        'warning',
        '/mixed: a best-effort publisher joined: recording best-effort',
    )
    fake.offers['/mixed'] = [BEST_EFFORT]
    assert book.scan(fake.graph()) == []  # best-effort already: matches every publisher
    assert book.topics['/mixed'].channel_id == 1 and len(book.writer.topics) == 1


def test_publish_time_is_the_header_stamp_else_the_send_time_log_time_the_receipt(book):
    fake = FakeGraph()
    fake.types = {'/state': ['test_msgs/msg/Stamped'], '/late': ['test_msgs/msg/Plain']}
    fake.offers = {'/state': [RELIABLE], '/late': [RELIABLE]}
    book.scan(fake.graph())
    stamped = b'\x00\x01\x00\x00' + struct.pack('<iI', 1000, 10_000_000) + bytes(12)
    unset = b'\x00\x01\x00\x00' + bytes(20)  # a zero stamp: not set
    plain = b'\x00\x01\x00\x00' + struct.pack('<iI', 7, 7)  # no Header: bytes are x
    book.keep('/state', stamped, {'received_timestamp': 5_000, 'source_timestamp': 4_000})
    book.keep('/state', unset, {'received_timestamp': 5_001, 'source_timestamp': 4_001})
    book.keep('/late', plain, {'received_timestamp': 6_000, 'source_timestamp': 5_500})
    book.keep('/late', plain, {'received_timestamp': 0, 'source_timestamp': 0})  # none given
    channels = {name: t.channel_id for name, t in book.topics.items()}
    assert book.writer.put_messages == [
        (channels['/state'], 5_000, 1000 * 10**9 + 10**7, stamped),
        (channels['/state'], 5_001, 4_001, unset),
        (channels['/late'], 6_000, 5_500, plain),
        (channels['/late'], 42, 42, plain),  # the clock's receipt time
    ]
    assert (book.topics['/state'].received, book.topics['/late'].received) == (2, 2)


def test_diagnostics_count_per_topic_and_report_drops_and_a_write_error_once(book):
    fake = FakeGraph()
    fake.types = {'/a': ['test_msgs/msg/Plain'], '/b': ['test_msgs/msg/Plain']}
    fake.offers = {'/a': [RELIABLE], '/b': [RELIABLE]}
    book.scan(fake.graph())
    for _ in range(3):
        book.keep('/a', b'\x00\x01\x00\x00', {'received_timestamp': 1, 'source_timestamp': 1})
    overall, a, b = book.statuses('/recorder')
    assert (overall.level, overall.name, overall.message) == (
        'ok',
        '/recorder',
        'recording 2 topics',
    )
    assert overall.hardware_id == 'run/session.mcap'
    assert overall.values == {'received': 3, 'written': 3, 'dropped': 0, 'queued': 0, 'files': 1}
    assert (a.name, a.level, a.message, a.values) == (
        '/recorder: /a',
        'ok',
        'recording',
        {'received': 3, 'written': 3, 'dropped': 0},
    )
    assert b.values == {'received': 0, 'written': 0, 'dropped': 0}
    book.writer.dropped[book.topics['/b'].channel_id] = 2
    overall, a, b = book.statuses('/recorder')
    assert (overall.level, b.level, b.message, overall.values['dropped']) == (
        'warn',
        'warn',
        'dropping',
        2,
    )
    book.writer.error = 'run/session.mcap: No space left on device'
    overall = book.statuses('/recorder')[0]
    assert (overall.level, overall.message) == ('error', book.writer.error)
    book.statuses('/recorder')
    errors = [text for level, text in book.logged if level == 'error']
    assert errors == ['recording stopped: run/session.mcap: No space left on device']


def test_close_completes_the_file_and_says_what_was_kept_per_topic(book):
    fake = FakeGraph()
    fake.types = {'/a': ['test_msgs/msg/Plain'], '/b': ['test_msgs/msg/Plain']}
    fake.offers = {'/a': [RELIABLE], '/b': [RELIABLE]}
    book.scan(fake.graph())
    for _ in range(2):
        book.keep('/b', b'\x00\x01\x00\x00', {'received_timestamp': 1, 'source_timestamp': 1})
    assert book.close('recorder') == [
        'recorder: /a: received 0, written 0',
        'recorder: /b: received 2, written 2',
        'recorder: recorded 2 messages on 2 topics to run/session.mcap',
        'recorder: status dropped 0',
    ]
    assert book.writer.closed
    book.writer.dropped[book.topics['/a'].channel_id] = 4
    book.writer.error = 'disk full'
    lines = book.close('recorder')
    assert lines[0] == 'recorder: /a: received 0, written 0, DROPPED 4'
    assert lines[2] == 'recorder: recording incomplete: disk full'
    # what the session runner reads of it: the messages lost over every topic
    assert statuses('recorder', lines, DROPPED) == ['4']


def test_each_topic_joined_is_said_to_the_supervisor_once(book):
    said = []
    book.on_status = lambda event, value: said.append((event, value))
    fake = FakeGraph()
    fake.types = {'/a': ['test_msgs/msg/Plain'], '/b': ['test_msgs/msg/Plain']}
    fake.offers = {'/a': [RELIABLE], '/b': []}  # /b has no publisher yet: not joined
    book.scan(fake.graph())
    book.scan(fake.graph())
    assert said == [(RECORDING, '/a')]
    fake.offers['/b'] = [RELIABLE]
    book.scan(fake.graph())
    assert said == [(RECORDING, '/a'), (RECORDING, '/b')]


def test_a_publishers_qos_profile_as_rosbag2_writes_it():
    policy = SimpleNamespace
    profile = SimpleNamespace(
        history=policy(short_key='keep_last'),
        depth=10,
        reliability=policy(short_key='reliable'),
        durability=policy(short_key='transient_local'),
        deadline=SimpleNamespace(nanoseconds=1_500_000_000),
        lifespan=SimpleNamespace(nanoseconds=0),
        liveliness=policy(short_key='automatic'),
        liveliness_lease_duration=SimpleNamespace(nanoseconds=2),
        avoid_ros_namespace_conventions=False,
    )
    assert qos_offer(profile) == {
        'history': 'keep_last',
        'depth': 10,
        'reliability': 'reliable',
        'durability': 'transient_local',
        'deadline': {'sec': 1, 'nsec': 500_000_000},
        'lifespan': {'sec': 0, 'nsec': 0},
        'liveliness': 'automatic',
        'liveliness_lease_duration': {'sec': 0, 'nsec': 2},
        'avoid_ros_namespace_conventions': False,
    }


def test_the_fake_definitions_are_complete(tmp_path):
    # the fixture's Stamped starts with a Header, so the book reads its stamp
    assert definitions(tmp_path).get('test_msgs/msg/Stamped').header_first
    with pytest.raises(DefinitionNotFound):
        definitions(tmp_path).get('nodef_msgs/msg/X')
