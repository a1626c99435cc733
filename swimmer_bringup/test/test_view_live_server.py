"""The live bridge's server and decisions, without ROS: the server's port handling
(view.live_server), which topics are served and subscribed with which QoS (view.topic_watch)."""

import socket

import pytest

from swimmer_bringup.view.live_server import LiveServer
from swimmer_bringup.view.topic_watch import (
    LATCHED_DEPTH,
    LIVE_DEPTH,
    Offer,
    ReaderQos,
    Subscribe,
    TopicWatch,
    reader_qos,
)
from swimmer_model.recording.message_schemas import DefinitionNotFound

LIVE = Offer(transient_local=False, depth=10, best_effort=False)
LATCHED = Offer(transient_local=True, depth=1, best_effort=False)
SENSOR = Offer(transient_local=False, depth=5, best_effort=True)
RELIABLE_LIVE = ReaderQos(LIVE_DEPTH, best_effort=False, transient_local=False)


def hidden(name: str) -> bool:
    return any(part.startswith('_') for part in name.split('/'))


class Graph:
    """Topics with their types and publishers' offers, and what was advertised."""

    def __init__(self, **topics) -> None:
        self.topics = {'/' + k: v for k, v in topics.items()}  # name: (types, offers)
        self.advertised: list[tuple[str, str]] = []

    def names_and_types(self):
        return [(name, types) for name, (types, _) in self.topics.items()]

    def publishers(self, name: str) -> int:
        return len(self.topics[name][1])

    def offers(self, name: str) -> list[Offer]:
        return self.topics.get(name, ((), []))[1]

    def advertise(self, name: str, type_name: str) -> None:
        if type_name.startswith('missing'):
            raise DefinitionNotFound(type_name)
        self.advertised.append((name, type_name))


def test_live_server_takes_a_free_port_when_its_own_is_busy():
    with socket.socket() as busy:
        busy.bind(('127.0.0.1', 0))
        busy.listen()
        port = busy.getsockname()[1]
        server = LiveServer(port)
        try:
            assert server.port not in (0, port)
            assert server.note == f'port {port} is in use: serving on {server.port} instead'
            assert server.url == f'ws://127.0.0.1:{server.port}'
            with pytest.raises(DefinitionNotFound):
                server.advertise('/x', 'no_such_pkg/msg/Nothing')
            server.advertise('/chatter', 'std_msgs/msg/String')
            assert server.topics == ['/chatter'] and server.watched() == []
        finally:
            server.stop()


def test_reader_qos_is_reliable_live_latched_for_shallow_transient_local_best_effort_if_any():
    assert reader_qos([LIVE]) == RELIABLE_LIVE
    assert reader_qos([]) == RELIABLE_LIVE
    assert reader_qos([LATCHED]) == ReaderQos(LATCHED_DEPTH, False, True)
    assert reader_qos([LATCHED, LIVE]) == RELIABLE_LIVE  # not every publisher latched
    deep = Offer(transient_local=True, depth=LATCHED_DEPTH + 1, best_effort=False)
    assert reader_qos([deep]) == RELIABLE_LIVE  # a deep transient-local one is a data stream
    assert reader_qos([LIVE, SENSOR]) == ReaderQos(LIVE_DEPTH, True, False)


def test_discovery_serves_published_single_typed_installed_unhidden_topics_and_says_why_not():
    graph = Graph(
        state=(['swimmer_msgs/msg/SwimmerState'], [LIVE]),
        lonely=(['std_msgs/msg/String'], []),
        twice=(['std_msgs/msg/String', 'std_msgs/msg/Int32'], [LIVE]),
        alien=(['missing_pkg/msg/Thing'], [LIVE]),
    )
    graph.topics['/_hidden/x'] = (['std_msgs/msg/String'], [LIVE])
    watch = TopicWatch([''], hidden)
    refused = watch.discover(graph.names_and_types(), graph.publishers, graph.advertise)
    assert refused == [
        ('/twice', 'it has several types (std_msgs/msg/String, std_msgs/msg/Int32)'),
        ('/alien', 'its type missing_pkg/msg/Thing is not installed here'),
    ]
    assert watch.types == {'/state': 'swimmer_msgs/msg/SwimmerState'}
    assert graph.advertised == [('/state', 'swimmer_msgs/msg/SwimmerState')]
    # A second scan: the refused are not tried (or said) again, the served not advertised again.
    assert watch.discover(graph.names_and_types(), graph.publishers, graph.advertise) == []
    assert len(graph.advertised) == 1
    graph.topics['/lonely'] = (['std_msgs/msg/String'], [LIVE])  # a publisher came
    watch.discover(graph.names_and_types(), graph.publishers, graph.advertise)
    assert set(watch.types) == {'/state', '/lonely'}


def test_only_the_listed_topics_are_served_when_some_are_listed():
    graph = Graph(a=(['std_msgs/msg/String'], [LIVE]), b=(['std_msgs/msg/String'], [LIVE]))
    graph.topics['/_hidden/x'] = (['std_msgs/msg/String'], [LIVE])
    watch = TopicWatch(['/b', '/_hidden/x', ''], hidden)
    watch.discover(graph.names_and_types(), graph.publishers, graph.advertise)
    assert set(watch.types) == {'/b', '/_hidden/x'}


def test_watched_topics_are_subscribed_resubscribed_on_a_qos_change_and_dropped():
    graph = Graph(
        tf=(['tf2_msgs/msg/TFMessage'], [LIVE]), walls=(['std_msgs/msg/String'], [LATCHED])
    )
    watch = TopicWatch([], hidden)
    watch.discover(graph.names_and_types(), graph.publishers, graph.advertise)
    changes = watch.follow(['/tf', '/walls', '/unknown'], graph.offers)
    assert changes.drop == []
    assert changes.subscribe == [
        Subscribe('/tf', RELIABLE_LIVE, 1),
        Subscribe('/walls', ReaderQos(LATCHED_DEPTH, False, True), 1),
    ]
    assert watch.follow(['/tf', '/walls'], graph.offers).subscribe == []  # nothing changed
    graph.topics['/tf'] = (['tf2_msgs/msg/TFMessage'], [])  # its publisher went away
    assert watch.follow(['/tf', '/walls'], graph.offers).subscribe == []  # no gap for that
    graph.topics['/tf'] = (['tf2_msgs/msg/TFMessage'], [LIVE, SENSOR])  # now one best-effort
    changes = watch.follow(['/tf', '/walls'], graph.offers)
    assert changes.subscribe == [Subscribe('/tf', ReaderQos(LIVE_DEPTH, True, False), 2)]
    changes = watch.follow(['/walls'], graph.offers)
    assert changes.drop == ['/tf'] and changes.subscribe == []
    assert set(watch.forwarding) == {'/walls'}


def test_diagnostics_and_the_shutdown_report_count_topics_and_messages():
    graph = Graph(a=(['std_msgs/msg/String'], [LIVE]), b=(['std_msgs/msg/String'], [LIVE]))
    watch = TopicWatch([], hidden)
    watch.discover(graph.names_and_types(), graph.publishers, graph.advertise)
    message, values = watch.diagnostics('ws://h:1', ['/a'], {'/a': 7})
    assert message == 'serving 2 topics, 1 watched'
    assert values == [('url', 'ws://h:1'), ('topics', '2'), ('watched', '/a'), ('sent', '7')]
    assert watch.sent_summary({'/a': 7, '/b': 3}) == 'sent 10 messages on 2 of 2 topics'
