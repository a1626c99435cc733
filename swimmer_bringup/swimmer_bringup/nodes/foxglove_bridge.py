"""foxglove_bridge node: every topic of the graph, live, to Foxglove over its WebSocket protocol.

Topics are found by scanning the graph every discovery_period and advertised as channels
with their complete ros2msg definitions (as recorded); a topic is subscribed only while a
client watches it, raw, and its CDR bytes are passed on undecoded (view.live_server; what
is served and subscribed, with which QoS: view.topic_watch). It runs as its own process and
never holds up a publisher: data topics are taken volatile and reliable (keep-last writers
never wait for a reader; a slow viewer loses its oldest messages in the server's backlog),
latched topics (/tf_static, the pool walls) transient-local so a viewer gets them.
Prints `foxglove_bridge: serving ws://HOST:PORT` before it is ready; /diagnostics reports
the clients' topics and the messages sent.
"""

import sys
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.node import Node
from rclpy.qos import QoSProfile
from rclpy.subscription import Subscription
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from swimmer_bringup.nodes.reader_qos import offers, qos_profile
from swimmer_bringup.view.live_server import LiveServer, LiveServerError
from swimmer_bringup.view.topic_watch import Offer, TopicWatch
from swimmer_model.recording.message_schemas import message_class
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import ParamSpec, declare
from swimmer_model.ros.raw_take import take_waiting
from swimmer_model.supervisor_lines import serving_line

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
DRAIN_LIMIT = 1000  # messages one callback takes before other callbacks get their turn


class FoxgloveBridge(Node):
    """Advertises the graph's topics and forwards the watched ones to the server, as
    view.topic_watch decides."""

    def __init__(self) -> None:
        super().__init__('foxglove_bridge')
        p = declare(self, PARAMS)
        self.watch = TopicWatch(p['topics'], topic_or_service_is_hidden)
        self._changed = self.create_guard_condition(self._follow_watchers)
        try:
            self.server = LiveServer(
                p['port'], p['host'], p['session_name'], on_watch=self._on_watch
            )
        except LiveServerError as error:
            raise NodeStartError(str(error)) from None
        if self.server.note:
            self.get_logger().warning(self.server.note)
        self._forwarding: dict[str, Subscription] = {}  # the watched topics'
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(p['discovery_period'], self._discover)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self._discover()
        print(serving_line('foxglove_bridge', self.server.url), flush=True)

    def _discover(self) -> None:
        for name, reason in self.watch.discover(
            self.get_topic_names_and_types(), self.count_publishers, self._advertise
        ):
            self.get_logger().warning(f'not serving {name}: {reason}')
        self._follow_watchers()

    def _advertise(self, topic: str, type_name: str) -> None:
        message_class(type_name)
        self.server.advertise(topic, type_name)

    def _on_watch(self, topic: str, watched: bool) -> None:
        """On the server's thread: hand over to the executor, never touch rclpy here."""
        self._changed.trigger()

    def _follow_watchers(self) -> None:
        """In the executor: subscribe to the topics now watched, drop the ones no longer."""
        changes = self.watch.follow(self.server.watched(), self._offers)
        for topic in changes.drop:
            self.destroy_subscription(self._forwarding.pop(topic))
        for change in changes.subscribe:
            if change.topic in self._forwarding:
                self.destroy_subscription(self._forwarding.pop(change.topic))
            self._subscribe(change.topic, qos_profile(change.qos), change.publishers)

    def _offers(self, topic: str) -> list[Offer]:
        return offers(self.get_publishers_info_by_topic(topic))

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
            message_class(self.watch.types[topic]), topic, forward, qos, raw=True
        )
        self._forwarding[topic] = subscription

    def _publish_diagnostics(self) -> None:
        server = self.server
        message, values = self.watch.diagnostics(server.url, server.watched(), server.sent)
        status = DiagnosticStatus(
            level=DiagnosticStatus.OK,
            name='foxglove_bridge',
            hardware_id=server.url,
            message=message,
            values=[KeyValue(key=key, value=value) for key, value in values],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def shutdown(self) -> None:
        self.server.stop()
        print(f'foxglove_bridge: {self.watch.sent_summary(self.server.sent)}', flush=True)


def main() -> None:
    sys.exit(run(FoxgloveBridge, 'foxglove_bridge', DESCRIPTION, PARAMS))


if __name__ == '__main__':
    main()
