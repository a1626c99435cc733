"""The live bridge's decisions, without ROS: which topics of the graph to serve, which to
subscribe to while clients watch them, and with which reader QoS.

A topic is served if it is wanted (every topic that is not hidden, or only those listed),
has a publisher (a subscriber alone names a topic with nothing to serve, as recorded), one
type, and that type's definition is installed; a refused topic is said once and not tried
again. A served topic is subscribed while a client watches it, with the QoS its publishers
call for (reader_qos); it is subscribed again only when that QoS changes while a publisher
is there, so a publisher that comes and goes costs no gap.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass

from swimmer_model.recording.message_schemas import DefinitionNotFound

LATCHED_DEPTH = 10  # a transient-local publisher this shallow holds state, not a data stream
LIVE_DEPTH = 1000  # messages a subscription holds between two takes (10 s of mocap)


@dataclass(frozen=True)
class Offer:
    """What one publisher offers: its durability, depth and reliability."""

    transient_local: bool
    depth: int
    best_effort: bool


@dataclass(frozen=True)
class ReaderQos:
    """The bridge's subscription QoS for a topic (keep-last)."""

    depth: int
    best_effort: bool
    transient_local: bool


def reader_qos(offers: Sequence[Offer]) -> ReaderQos:
    """The QoS for a topic's publishers.

    Reliable, as the recorder: a keep-last writer never waits for a reader's acks, and a
    reader that falls behind gets the losses resent; best-effort where a publisher offers
    only that (a reliable reader would not match it). Transient-local for latched topics
    (every publisher transient-local and shallow), so a viewer gets their state.
    """
    latched = bool(offers) and all(
        offer.transient_local and offer.depth <= LATCHED_DEPTH for offer in offers
    )
    best_effort = any(offer.best_effort for offer in offers)
    return ReaderQos(LATCHED_DEPTH if latched else LIVE_DEPTH, best_effort, latched)


@dataclass(frozen=True)
class Subscribe:
    """Subscribe to topic with qos (dropping its current subscription first, if any)."""

    topic: str
    qos: ReaderQos
    publishers: int


@dataclass(frozen=True)
class Changes:
    """What following the watchers asks of the node."""

    drop: list[str]  # topics whose subscription goes
    subscribe: list[Subscribe]


class TopicWatch:
    """The served topics, the refused ones, and the QoS of each topic subscribed."""

    def __init__(self, wanted: Iterable[str], hidden: Callable[[str], bool]) -> None:
        """wanted: the topics to serve ('' entries ignored; none: every topic not hidden)."""
        self.wanted = {topic for topic in wanted if topic}
        self._hidden = hidden
        self.types: dict[str, str] = {}  # served topics and their type
        self.refused: set[str] = set()
        self.forwarding: dict[str, ReaderQos] = {}  # subscribed topics

    def discover(
        self,
        graph: Iterable[tuple[str, Sequence[str]]],
        publishers: Callable[[str], int],
        advertise: Callable[[str, str], None],
    ) -> list[tuple[str, str]]:
        """Serve the new topics of the graph ((name, types) pairs), `advertise` each (it
        raises ImportError, AttributeError or DefinitionNotFound for a type not installed
        here); the topics refused now, with why."""
        refused = []
        for name, types in graph:
            if name in self.types or name in self.refused:
                continue
            if (name not in self.wanted) if self.wanted else self._hidden(name):
                continue
            if not publishers(name):
                continue
            if len(types) != 1:
                refused.append((name, f'it has several types ({", ".join(types)})'))
                continue
            try:
                advertise(name, types[0])
            except (ImportError, AttributeError, DefinitionNotFound):
                refused.append((name, f'its type {types[0]} is not installed here'))
                continue
            self.types[name] = types[0]
        self.refused.update(name for name, _ in refused)
        return refused

    def follow(self, watched: Iterable[str], offers: Callable[[str], Sequence[Offer]]) -> Changes:
        """The subscriptions to drop and to make for the topics now watched; also on every
        discovery scan, for a change of the publishers' QoS."""
        watched = {topic for topic in watched if topic in self.types}
        drop = sorted(set(self.forwarding) - watched)
        for topic in drop:
            del self.forwarding[topic]
        subscribe = []
        for topic in sorted(watched):
            found = offers(topic)
            qos = reader_qos(found)
            current = self.forwarding.get(topic)
            if current is not None and (current == qos or not found):
                continue
            self.forwarding[topic] = qos
            subscribe.append(Subscribe(topic, qos, len(found)))
        return Changes(drop, subscribe)

    def diagnostics(
        self, url: str, watched: Sequence[str], sent: Mapping[str, int]
    ) -> tuple[str, list[tuple[str, str]]]:
        """The diagnostics message and key/value pairs, for the watched topics and the
        messages sent per topic."""
        return f'serving {len(self.types)} topics, {len(watched)} watched', [
            ('url', url),
            ('topics', str(len(self.types))),
            ('watched', ' '.join(watched)),
            ('sent', str(sum(sent.values()))),
        ]

    def sent_summary(self, sent: Mapping[str, int]) -> str:
        """The shutdown report: messages sent, on how many of the served topics."""
        return f'sent {sum(sent.values())} messages on {len(sent)} of {len(self.types)} topics'
