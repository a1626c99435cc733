"""Recorder node: every topic of the graph (or a list), raw CDR, into an MCAP recording.

The graph is scanned every discovery_period; recording.topic_book says which topics to join
and with which QoS (a deep queue each). A subscription callback takes everything DDS already
holds for its topic and queues it for the writer thread (BackgroundWriter), so compression
and the disk never hold up reception. Configs and run identity: metadata (recorder_setup).

SIGINT or SIGTERM: everything received is written and the file completed (summary, indexes).
A failed write (disk full) ends the node at once with one line naming the file and exit code
1, so a session stops instead of running on unrecorded. SIGKILL: every chunk closed so far
(chunk_size bytes or chunk_duration s) is on disk; swimmer_bringup.recover completes the file.
/diagnostics: messages received, written, dropped per topic; the log: each join, the counts.
"""

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from swimmer_bringup.recording import recorder_setup as setup
from swimmer_bringup.recording.parameters import RecorderParams
from swimmer_bringup.recording.topic_book import Graph, Subscribe, TopicBook, qos_offer
from swimmer_model.recording.writer import BackgroundWriter, RecordingWriter
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeFailed, NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.raw_take import take_waiting
from swimmer_model.supervisor_lines import status_printer

DESCRIPTION = __doc__.split('\n\n')[0]
PARAMS = param_specs(RecorderParams)
ERROR_CHECK_PERIOD = 0.1  # s between looks at the writer's error
DRAIN_LIMIT = 1000  # messages one callback takes before other callbacks get their turn
LEVELS = {'ok': DiagnosticStatus.OK, 'warn': DiagnosticStatus.WARN, 'error': DiagnosticStatus.ERROR}


class Recorder(Node):
    """Joins topics as the book asks and feeds their messages to it."""

    def __init__(self) -> None:
        super().__init__('recorder')
        self._params = p = declare(self, PARAMS)
        wanted = {self._full_name(name) for name in p['topics'] if name}
        try:
            options = setup.writer_options(p)
            metadata = setup.metadata_records(
                p,
                self._ask,
                self.get_logger(),
                self.get_namespace(),
                self.context.get_domain_id(),
            )
            writer = RecordingWriter(setup.output_path(p['output']), options, metadata)
        except setup.SetupError as error:
            raise NodeStartError(str(error)) from None
        except OSError as error:
            raise NodeStartError(f'cannot record to {error.filename}: {error.strerror}') from None
        self._writer = BackgroundWriter(writer)
        hidden, say = topic_or_service_is_hidden, status_printer('recorder')
        self._book = TopicBook(self._writer, wanted, hidden, self.get_logger(), on_status=say)
        self._graph = Graph(self.get_topic_names_and_types, self._offers, self.count_publishers)
        self._by_topic = {}
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(p['discovery_period'], self._discover)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self.create_timer(ERROR_CHECK_PERIOD, self._check_writer)
        self.get_logger().info(
            f'recording to {writer.paths[0]}'
            + (' and further parts' if options.split else '')
            + f', {"every topic" if not wanted else ", ".join(sorted(wanted))}'
        )
        self._discover()

    def _ask(self, node: str, parameter: str, timeout: float) -> str:
        """A running node's string parameter, over its parameter services ('' if none)."""
        client = AsyncParameterClient(self, node)
        if not client.wait_for_services(timeout):
            return ''
        future = client.get_parameters([parameter])
        rclpy.spin_until_future_complete(self, future, timeout_sec=self._params['config_wait'])
        values = future.result().values if future.done() and future.result() else []
        return values[0].string_value if values else ''

    def _check_writer(self) -> None:
        """A failed write ends the recorder: the session must not run on unrecorded."""
        if self._writer.error:
            raise NodeFailed(f'recording stopped: {self._writer.error}')

    def _full_name(self, topic: str) -> str:
        try:
            return expand_topic_name(topic, self.get_name(), self.get_namespace())
        except ValueError as error:
            raise NodeStartError(f'topics: {topic!r} is not a topic name: {error}') from None

    def _offers(self, topic: str) -> list[dict]:
        return [qos_offer(info.qos_profile) for info in self.get_publishers_info_by_topic(topic)]

    def _discover(self) -> None:
        for order in self._book.scan(self._graph):
            self._subscribe(order)

    def _subscribe(self, order: Subscribe) -> None:
        if order.topic in self._by_topic:
            self.destroy_subscription(self._by_topic.pop(order.topic))
        qos = QoSProfile(
            depth=self._params['qos_depth'],
            reliability=ReliabilityPolicy[order.reliability.upper()],
            durability=DurabilityPolicy[order.durability.upper()],
        )

        def on_message(data: bytes, info: dict) -> None:
            """Keep this message and whatever else is already waiting (raw_take)."""
            self._book.keep(order.topic, data, info)
            for taken in take_waiting(self._by_topic[order.topic], DRAIN_LIMIT):
                self._book.keep(order.topic, *taken)

        self._by_topic[order.topic] = self.create_subscription(
            order.msg_type, order.topic, on_message, qos, raw=True
        )

    def _publish_diagnostics(self) -> None:
        statuses = [
            DiagnosticStatus(
                level=LEVELS[s.level],
                name=s.name,
                hardware_id=s.hardware_id,
                message=s.message,
                values=[KeyValue(key=key, value=str(value)) for key, value in s.values.items()],
            )
            for s in self._book.statuses(self.get_fully_qualified_name())
        ]
        array = DiagnosticArray(status=statuses)
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def shutdown(self) -> None:
        """Complete the file and print what was kept per topic (printed, not logged: the
        context, and with it /rosout, is already shut down)."""
        print('\n'.join(self._book.close(self.get_name())), flush=True)


def main() -> None:
    exit_now(run(Recorder, 'recorder', DESCRIPTION, PARAMS))


if __name__ == '__main__':
    main()
