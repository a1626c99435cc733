"""The recorder's topic bookkeeping: which topics to join with which QoS, and what was kept.

Topics are joined as graph scans find them, with a QoS adapted to their publishers
(rosbag2's rule, schema.adapted_qos): transient-local only when every publisher offers it
(the latched topics, /tf_static and the pool's walls, whose one message was sent before the
recorder joined; the data streams are volatile, so no history arrives in a burst), reliable
while every publisher offers reliable, and re-joined best-effort when a best-effort publisher
appears, so no publisher is ever left unrecorded. A topic with several types or a type not
installed here is refused once, with a warning. Log time is the receipt time; publish time
is the std_msgs/Header stamp, read from the CDR bytes, for types that start with one, else
the publisher's send time.

Pure: the recorder node feeds the book graph scans (QoS as rosbag2's plain values) and the
messages it receives, and makes the subscriptions the book asks for; the clock is injected.
"""

import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from swimmer_model.control.log import Log
from swimmer_model.recording.message_schemas import (
    QOS_KEYS,
    DefinitionNotFound,
    MessageDefinitions,
    adapted_qos,
    duration_yaml,
    header_stamp_ns,
    message_class,
    offered_qos_yaml,
)
from swimmer_model.recording.writer import BackgroundWriter
from swimmer_model.supervisor_lines import DROPPED, RECORDING, status_line


@dataclass(frozen=True)
class Graph:
    """What the book asks the ROS graph, answered by the node."""

    topics: Callable[[], list[tuple[str, list[str]]]]  # (name, type names) of every topic
    publishers: Callable[[str], list[dict]]  # the QoS each publisher offers (qos_offer)
    publisher_count: Callable[[str], int]


@dataclass(frozen=True)
class Subscribe:
    """A subscription the node is to make (replacing the topic's earlier one, if any)."""

    topic: str
    msg_type: type
    reliability: str  # 'reliable' | 'best_effort'
    durability: str  # 'volatile' | 'transient_local'


@dataclass(frozen=True)
class Status:
    """One /diagnostics status as plain values."""

    level: str  # 'ok' | 'warn' | 'error'
    name: str
    hardware_id: str
    message: str
    values: dict[str, int]


@dataclass
class _Topic:
    channel_id: int
    header_first: bool
    msg_type: type
    reliability: str
    received: int = 0
    publishers: int = 0  # publishers seen at the last look (the book re-checks QoS)


@dataclass
class TopicBook:
    """The recorded topics of one recording and their counts."""

    writer: BackgroundWriter
    wanted: set[str]  # full topic names to record; empty: every topic not hidden
    hidden: Callable[[str], bool]
    log: Log  # the node's logger
    definitions: MessageDefinitions = field(default_factory=MessageDefinitions)
    installed: Callable[[str], type] = message_class
    now_ns: Callable[[], int] = time.time_ns  # receipt time when DDS gives none
    # the supervisor's status events (swimmer_model.supervisor_lines): a topic joined
    on_status: Callable[[str, str], None] = lambda event, value: None
    topics: dict[str, _Topic] = field(default_factory=dict, init=False)
    _refused: set[str] = field(default_factory=set, init=False)
    _error_reported: bool = field(default=False, init=False)

    def scan(self, graph: Graph) -> list[Subscribe]:
        """Join the new topics of interest, re-join those a best-effort publisher joined."""
        orders = []
        for name, types in graph.topics():
            if name in self.topics:
                orders += self._adapt(name, graph)
            elif name not in self._refused and (
                name in self.wanted if self.wanted else not self.hidden(name)
            ):
                orders += self._join(name, types, graph)
        return orders

    def _join(self, name: str, types: list[str], graph: Graph) -> list[Subscribe]:
        offers = graph.publishers(name)
        if not offers:
            return []  # nothing to record yet, and no QoS to match
        if len(types) != 1:
            return self._refuse(name, f'it has several types ({", ".join(types)})')
        try:
            msg_type = self.installed(types[0])
        except (ImportError, AttributeError, DefinitionNotFound):
            return self._refuse(name, f'its type {types[0]} is not installed here')
        reliability, durability = adapted_qos(offers)
        definition = self.definitions.get_or_empty(types[0])
        if not definition.encoding:
            self.log.warning(
                f'{name}: no .msg definition of {types[0]} installed: recorded without a schema',
            )
        channel_id = self.writer.add_topic(name, definition, offered_qos_yaml(offers))
        self.topics[name] = _Topic(channel_id, definition.header_first, msg_type, reliability)
        self.log.info(f'recording {name} [{types[0]}] ({reliability}, {durability})')
        self.on_status(RECORDING, name)
        return [Subscribe(name, msg_type, reliability, durability)]

    def _adapt(self, name: str, graph: Graph) -> list[Subscribe]:
        """Re-join best-effort when a best-effort publisher appeared (a reliable reader does
        not match one); the messages of the others are still taken."""
        topic = self.topics[name]
        if topic.reliability != 'reliable':
            return []
        count = graph.publisher_count(name)
        if count == topic.publishers:
            return []  # nobody joined or left since the last look
        topic.publishers = count
        if all(offer.get('reliability') == 'reliable' for offer in graph.publishers(name)):
            return []
        topic.reliability = 'best_effort'
        self.log.warning(f'{name}: a best-effort publisher joined: recording best-effort')
        return [Subscribe(name, topic.msg_type, 'best_effort', 'volatile')]

    def _refuse(self, name: str, reason: str) -> list[Subscribe]:
        self._refused.add(name)
        self.log.warning(f'not recording {name}: {reason}')
        return []

    def keep(self, name: str, data: bytes, info: Mapping[str, int]) -> None:
        """Queue one received message for the writer; info holds its received_timestamp and
        source_timestamp [ns] as a raw take gives them (0 when DDS gives none)."""
        topic = self.topics[name]
        log_time = info['received_timestamp'] or self.now_ns()
        # The Header stamp where the type starts with one (and it is set), else the send time.
        publish_time = (topic.header_first and header_stamp_ns(data)) or (
            info['source_timestamp'] or log_time
        )
        topic.received += 1
        self.writer.put(topic.channel_id, log_time, publish_time, data)

    def statuses(self, node_name: str) -> list[Status]:
        """The recording's /diagnostics: overall, then per topic; logs a write error once."""
        writer = self.writer
        if writer.error and not self._error_reported:
            self._error_reported = True
            self.log.error(f'recording stopped: {writer.error}')
        dropped = sum(writer.dropped.values())
        file = str(writer.paths[-1])
        overall = Status(
            'error' if writer.error else 'warn' if dropped else 'ok',
            node_name,
            file,
            writer.error or f'recording {len(self.topics)} topics',
            {
                'received': sum(t.received for t in self.topics.values()),
                'written': sum(writer.written.values()),
                'dropped': dropped,
                'queued': writer.queued,
                'files': len(writer.paths),
            },
        )
        return [overall] + [
            Status(
                'warn' if writer.dropped[t.channel_id] else 'ok',
                f'{node_name}: {name}',
                file,
                'dropping' if writer.dropped[t.channel_id] else 'recording',
                {
                    'received': t.received,
                    'written': writer.written[t.channel_id],
                    'dropped': writer.dropped[t.channel_id],
                },
            )
            for name, t in sorted(self.topics.items())
        ]

    def close(self, node_name: str) -> list[str]:
        """Write what is queued, complete the file; the lines of what was kept per topic."""
        writer = self.writer
        writer.close()  # after a write error the file is left as it is, for recover
        lines = []
        for name, topic in sorted(self.topics.items()):
            dropped = writer.dropped[topic.channel_id]
            lost = f', DROPPED {dropped}' if dropped else ''
            lines.append(
                f'{node_name}: {name}: received {topic.received}, '
                f'written {writer.written[topic.channel_id]}{lost}'
            )
        if writer.error:
            lines.append(f'{node_name}: recording incomplete: {writer.error}')
        lines.append(
            f'{node_name}: recorded {sum(writer.written.values())} messages on '
            f'{len(self.topics)} topics to {", ".join(str(p) for p in writer.paths)}'
        )
        lines.append(status_line(node_name, DROPPED, sum(writer.dropped.values())))
        return lines


def qos_offer(profile: object) -> dict:
    """A publisher's QoS profile as one entry of rosbag2's offered_qos_profiles: policies by
    their short keys, durations as {sec, nsec} (read by attribute: no rclpy needed)."""
    offer: dict[str, object] = {}
    for key in QOS_KEYS:
        value = getattr(profile, key)
        if hasattr(value, 'short_key'):
            value = value.short_key
        elif hasattr(value, 'nanoseconds'):
            value = duration_yaml(value.nanoseconds)
        offer[key] = value
    return offer
