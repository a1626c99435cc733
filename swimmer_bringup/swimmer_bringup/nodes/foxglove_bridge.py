"""foxglove_bridge node: every topic of the graph, live, to Foxglove over its WebSocket protocol.

Topics are found by scanning the graph every discovery_period and advertised as channels
with their complete ros2msg definitions (as recorded); a topic is subscribed only while a
client watches it, raw, and its CDR bytes are passed on undecoded (view.live_server). It
runs as its own process and never holds up a publisher: data topics are taken volatile and
reliable (keep-last writers never wait for a reader; a slow viewer loses its oldest
messages in the server's backlog), latched topics (/tf_static, the pool walls)
transient-local so a viewer gets them.
Prints `foxglove_bridge: serving ws://HOST:PORT` before it is ready; /diagnostics reports
the clients' topics and the messages sent.
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from swimmer_bringup.view.live_server import LiveServer, LiveServerError
from swimmer_model.recording.schema import DefinitionNotFound, message_class
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import ParamSpec, declare
from swimmer_model.ros.raw_take import take_waiting
from swimmer_model.ros.ready import serving_line

DESCRIPTION = __doc__.split('\n\n')[0]
PARAMS = (
    ParamSpec('port', 8765, 'WebSocket port, 0 = any free port', 0, 65535, read_only=True),
    ParamSpec(
        'host', '127.0.0.1', 'address to serve on (0.0.0.0: every interface)', read_only=True
    ),
    ParamSpec('topics', [''], "topics to serve, [''] = every topic", read_only=True),
    ParamSpec('session_name', 'swimmer', 'server name shown by Foxglove', read_only=True),
    ParamSpec('discovery_period', 0.5, 's between scans of the graph', 0.05, 60.0, read_only=True),
    ParamSpec(
        'diagnostics_period', 1.0, 's between /diagnostics reports', 0.05, 3600.0, read_only=True
    ),
)
LATCHED_DEPTH = 10  # a transient-local publisher this shallow holds state, not a data stream
LIVE_DEPTH = 1000  # messages a subscription holds between two takes (10 s of mocap)
DRAIN_LIMIT = 1000  # messages one callback takes before other callbacks get their turn


class FoxgloveBridge(Node):
    """Advertises the graph's topics and forwards the watched ones to the server."""

    def __init__(self) -> None:
        super().__init__('foxglove_bridge')
        self._params = p = declare(self, PARAMS)
        self._wanted = {topic for topic in p['topics'] if topic}
        self._changed = self.create_guard_condition(self._follow_watchers)
        try:
            self.server = LiveServer(
                p['port'], p['host'], p['session_name'], on_watch=self._on_watch
            )
        except LiveServerError as error:
            raise NodeStartError(str(error)) from None
        if self.server.note:
            self.get_logger().warning(self.server.note)
        self._types: dict[str, str] = {}
        # Watched topics: the subscription and its QoS, chosen for the publishers.
        self._forwarding: dict[str, tuple[Subscription, QoSProfile]] = {}
        self._refused: set[str] = set()
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(p['discovery_period'], self._discover)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self._discover()
        print(serving_line('foxglove_bridge', self.server.url), flush=True)

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._types or name in self._refused:
                continue
            if (name not in self._wanted) if self._wanted else topic_or_service_is_hidden(name):
                continue
            if not self.count_publishers(name):
                continue  # a subscriber alone names a topic with nothing to serve, as recorded
            if len(types) != 1:
                self._refuse(name, f'it has several types ({", ".join(types)})')
                continue
            try:
                message_class(types[0])
                self.server.advertise(name, types[0])
            except (ImportError, AttributeError, DefinitionNotFound):
                self._refuse(name, f'its type {types[0]} is not installed here')
                continue
            self._types[name] = types[0]
        self._follow_watchers()

    def _refuse(self, name: str, reason: str) -> None:
        self._refused.add(name)
        self.get_logger().warning(f'not serving {name}: {reason}')

    def _on_watch(self, topic: str, watched: bool) -> None:
        """On the server's thread: hand over to the executor, never touch rclpy here."""
        self._changed.trigger()

    def _follow_watchers(self) -> None:
        """In the executor: subscribe to the topics now watched, drop the ones no longer.

        Also on every discovery scan: a topic whose publishers now call for another QoS
        (latched or live, reliable or best-effort) is subscribed again with it; otherwise the
        subscription stays, so a publisher that comes and goes costs no gap.
        """
        watched = {topic for topic in self.server.watched() if topic in self._types}
        for topic in set(self._forwarding) - watched:
            self.destroy_subscription(self._forwarding.pop(topic)[0])
        for topic in watched:
            publishers = self.get_publishers_info_by_topic(topic)
            qos = _reader_qos(publishers)
            current = self._forwarding.get(topic)
            if current is not None and (current[1] == qos or not publishers):
                continue
            if current is not None:
                self.destroy_subscription(self._forwarding.pop(topic)[0])
            self._subscribe(topic, qos, len(publishers))

    def _subscribe(self, topic: str, qos: QoSProfile, publishers: int) -> None:
        self.get_logger().info(
            f'serving {topic} ({qos.reliability.short_key}, {qos.durability.short_key}) to '
            f'{publishers} publisher(s)'
        )
        server = self.server
        subscription = None

        def forward(data: bytes, info: dict) -> None:
            server.log(topic, data, info['received_timestamp'] or time.time_ns())
            for taken, more in take_waiting(subscription, DRAIN_LIMIT):
                server.log(topic, taken, more['received_timestamp'] or time.time_ns())

        subscription = self.create_subscription(
            message_class(self._types[topic]), topic, forward, qos, raw=True
        )
        self._forwarding[topic] = (subscription, qos)

    def _publish_diagnostics(self) -> None:
        watched = self.server.watched()
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name='foxglove_bridge',
            hardware_id=self.server.url,
            message=f'serving {len(self._types)} topics, {len(watched)} watched',
            values=[
                KeyValue(key='url', value=self.server.url),
                KeyValue(key='topics', value=str(len(self._types))),
                KeyValue(key='watched', value=' '.join(watched)),
                KeyValue(key='sent', value=str(sum(self.server.sent.values()))),
            ],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def shutdown(self) -> None:
        self.server.stop()
        print(
            f'foxglove_bridge: sent {sum(self.server.sent.values())} messages on '
            f'{len(self.server.sent)} of {len(self._types)} topics',
            flush=True,
        )


def _reader_qos(publishers: list[TopicEndpointInfo]) -> QoSProfile:
    """The bridge's QoS for a topic's publishers.

    Reliable, as the recorder: a keep-last writer never waits for a reader's acks, and a
    reader that falls behind gets the losses resent; best-effort where a publisher offers
    only that (a reliable reader would not match it). Transient-local for latched topics
    (every publisher transient-local and shallow), so a viewer gets their state.
    """
    latched = bool(publishers) and all(
        info.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
        and info.qos_profile.depth <= LATCHED_DEPTH
        for info in publishers
    )
    best_effort = any(
        info.qos_profile.reliability == ReliabilityPolicy.BEST_EFFORT for info in publishers
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=LATCHED_DEPTH if latched else LIVE_DEPTH,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def main() -> None:
    sys.exit(run(FoxgloveBridge, 'foxglove_bridge', DESCRIPTION, PARAMS))


if __name__ == '__main__':
    main()
