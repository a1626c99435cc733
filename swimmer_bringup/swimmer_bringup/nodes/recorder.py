"""Recorder node: every topic of the graph (or a list), raw CDR, into an MCAP recording.

Topics are found by scanning the graph every discovery_period and joined as they appear,
with a QoS adapted to their publishers (reliable, and transient_local, when all of them
offer it) and a deep queue. A subscription callback takes everything DDS already holds for
its topic and queues it for the writer thread (mcap_writer.BackgroundWriter), so compression
and the disk never hold up reception. Log time is the receipt time; publish time is the
std_msgs/Header stamp, read from the CDR bytes, for types that start with one, else the
publisher's send time. The session description and robot config go in as metadata records
'session' and 'robot' ({path, yaml}).

SIGINT or SIGTERM: everything received is written and the file completed (summary,
indexes). SIGKILL: every chunk closed so far is on disk (chunks close at chunk_size bytes or
chunk_duration seconds). /diagnostics reports per topic the messages received, written and
dropped; the log has a line per topic joined and the counts at the end.
"""

import sys
import time
from pathlib import Path

import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from swimmer_bringup.recording.parameters import RecorderParams
from swimmer_bringup.recording.writer import BackgroundWriter, RecordingWriter, WriterOptions
from swimmer_model.recording.schema import (
    DefinitionNotFound,
    MessageDefinitions,
    adapted_qos,
    duration_yaml,
    header_stamp_ns,
    message_class,
    offered_qos_yaml,
)
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs

DESCRIPTION = __doc__.split('\n\n')[0]
PARAMS = param_specs(RecorderParams)
NS_PER_S = 1_000_000_000
BYTES_PER_MB = 1_000_000
DRAIN_LIMIT = 1000  # messages one callback takes before other callbacks get their turn


class _TopicRecording:
    """One recorded topic: its subscription, channel and count of messages received."""

    def __init__(self, writer: BackgroundWriter, channel_id: int, header_first: bool) -> None:
        self._put = writer.put
        self.channel_id = channel_id
        self._header_first = header_first
        self.subscription: Subscription | None = None
        self.received = 0

    def on_message(self, data: bytes, info: dict) -> None:
        """Keep this message and whatever else is already waiting.

        One executor wake-up per message costs more than the message; taking the queue in
        one go is what lets a Python recorder keep up with thousands of messages a second.
        """
        self._keep(data, info)
        handle, msg_type = self.subscription.handle, self.subscription.msg_type
        with handle:
            for _ in range(DRAIN_LIMIT):
                taken = handle.take_message(msg_type, True)
                if taken is None:
                    break
                self._keep(*taken)

    def _keep(self, data: bytes, info: dict) -> None:
        log_time = info['received_timestamp'] or time.time_ns()
        # The Header stamp where the type starts with one (and it is set), else the send time.
        publish_time = (self._header_first and header_stamp_ns(data)) or (
            info['source_timestamp'] or log_time
        )
        self.received += 1
        self._put(self.channel_id, log_time, publish_time, data)


class Recorder(Node):
    """Joins topics as they appear and writes their messages to an MCAP recording."""

    def __init__(self) -> None:
        super().__init__('recorder')
        self._params = p = declare(self, PARAMS)
        self._wanted = {self._full_name(name) for name in p['topics'] if name}
        output = Path(p['output'] or time.strftime('recording_%Y%m%d_%H%M%S.mcap'))
        try:
            options = WriterOptions(
                chunk_size=p['chunk_size'],
                chunk_duration=int(p['chunk_duration'] * NS_PER_S),
                compression=p['compression'],
                split_size=int(p['split_size_mb'] * BYTES_PER_MB),
                split_duration=int(p['split_duration'] * NS_PER_S),
            )
        except ValueError as error:
            raise NodeStartError(str(error)) from None
        metadata = {
            name: _config_metadata(path)
            for name, path in (
                ('session', p['session_file']),
                ('robot', p['robot_config']),
                ('preflight', p['preflight_file']),
            )
            if path
        }
        try:
            writer = RecordingWriter(output, options, metadata)
        except OSError as error:
            raise NodeStartError(f'cannot record to {error.filename}: {error.strerror}') from None
        self._writer = BackgroundWriter(writer)
        self._definitions = MessageDefinitions()
        self._topics: dict[str, _TopicRecording] = {}
        self._refused: set[str] = set()
        self._error_reported = False
        self._diagnostics = self.create_publisher(DiagnosticArray, '/diagnostics', 10)
        self.create_timer(p['discovery_period'], self._discover)
        self.create_timer(p['diagnostics_period'], self._publish_diagnostics)
        self.get_logger().info(
            f'recording to {writer.paths[0]}'
            + (' and further parts' if options.split else '')
            + f', {"every topic" if not self._wanted else ", ".join(sorted(self._wanted))}'
        )
        self._discover()

    def _full_name(self, topic: str) -> str:
        try:
            return expand_topic_name(topic, self.get_name(), self.get_namespace())
        except ValueError as error:
            raise NodeStartError(f'topics: {topic!r} is not a topic name: {error}') from None

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._topics or name in self._refused:
                continue
            if (name not in self._wanted) if self._wanted else topic_or_service_is_hidden(name):
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if not publishers:
                continue  # nothing to record yet, and no QoS to match
            if len(types) != 1:
                self._refuse(name, f'it has several types ({", ".join(types)})')
                continue
            try:
                msg_type = message_class(types[0])
            except (ImportError, AttributeError, DefinitionNotFound):
                self._refuse(name, f'its type {types[0]} is not installed here')
                continue
            self._join(name, types[0], msg_type, publishers)

    def _join(
        self, name: str, type_name: str, msg_type: type, publishers: list[TopicEndpointInfo]
    ) -> None:
        offers = [_qos_yaml_dict(info.qos_profile) for info in publishers]
        reliability, durability = adapted_qos(offers)
        definition = self._definitions.get_or_empty(type_name)
        if not definition.encoding:
            self.get_logger().warning(
                f'{name}: no .msg definition of {type_name} installed: recorded without a schema'
            )
        topic = _TopicRecording(
            self._writer,
            self._writer.add_topic(name, definition, offered_qos_yaml(offers)),
            definition.header_first,
        )
        qos = QoSProfile(
            depth=self._params['qos_depth'],
            reliability=ReliabilityPolicy[reliability.upper()],
            durability=DurabilityPolicy[durability.upper()],
        )
        topic.subscription = self.create_subscription(
            msg_type, name, topic.on_message, qos, raw=True
        )
        self._topics[name] = topic
        self.get_logger().info(f'recording {name} [{type_name}] ({reliability}, {durability})')

    def _refuse(self, name: str, reason: str) -> None:
        self._refused.add(name)
        self.get_logger().warning(f'not recording {name}: {reason}')

    def _publish_diagnostics(self) -> None:
        writer = self._writer
        if writer.error and not self._error_reported:
            self._error_reported = True
            self.get_logger().error(f'recording stopped: {writer.error}')
        dropped = sum(writer.dropped.values())
        level = (
            DiagnosticStatus.ERROR
            if writer.error
            else DiagnosticStatus.WARN
            if dropped
            else DiagnosticStatus.OK
        )
        overall = DiagnosticStatus(
            level=level,
            name='recorder',
            hardware_id=str(writer.paths[-1]),
            message=writer.error or f'recording {len(self._topics)} topics',
            values=_values(
                received=sum(t.received for t in self._topics.values()),
                written=sum(writer.written.values()),
                dropped=dropped,
                queued=writer.queued,
                files=len(writer.paths),
            ),
        )
        statuses = [overall] + [
            DiagnosticStatus(
                level=DiagnosticStatus.WARN
                if writer.dropped[t.channel_id]
                else DiagnosticStatus.OK,
                name=f'recorder: {name}',
                hardware_id=str(writer.paths[-1]),
                message='dropping' if writer.dropped[t.channel_id] else 'recording',
                values=_values(
                    received=t.received,
                    written=writer.written[t.channel_id],
                    dropped=writer.dropped[t.channel_id],
                ),
            )
            for name, t in sorted(self._topics.items())
        ]
        array = DiagnosticArray(status=statuses)
        array.header.stamp = self.get_clock().now().to_msg()
        self._diagnostics.publish(array)

    def shutdown(self) -> None:
        """Write what is queued, complete the file, and print what was kept per topic.

        Printed, not logged: the context (and with it /rosout) is already shut down.
        """
        writer = self._writer
        writer.close()
        name = self.get_name()
        for topic_name, topic in sorted(self._topics.items()):
            dropped = writer.dropped[topic.channel_id]
            lost = f', DROPPED {dropped}' if dropped else ''
            print(
                f'{name}: {topic_name}: received {topic.received}, '
                f'written {writer.written[topic.channel_id]}{lost}'
            )
        if writer.error:
            print(f'{name}: recording incomplete: {writer.error}')
        print(
            f'{name}: recorded {sum(writer.written.values())} messages on {len(self._topics)} '
            f'topics to {", ".join(str(p) for p in writer.paths)}',
            flush=True,
        )


def _config_metadata(path: str) -> dict[str, str]:
    """A config file as a metadata record: its absolute path and YAML text (checked)."""
    try:
        text = Path(path).read_text()
        yaml.safe_load(text)
    except OSError as error:
        raise NodeStartError(f'cannot read {path}: {error.strerror}') from None
    except yaml.YAMLError as error:
        raise NodeStartError(f'{path} is not YAML: {getattr(error, "problem", error)}') from None
    return {'path': str(Path(path).resolve()), 'yaml': text}


def _qos_yaml_dict(profile: QoSProfile) -> dict:
    """A publisher's QoS as one entry of rosbag2's offered_qos_profiles."""
    return {
        'history': profile.history.short_key,
        'depth': profile.depth,
        'reliability': profile.reliability.short_key,
        'durability': profile.durability.short_key,
        'deadline': duration_yaml(profile.deadline.nanoseconds),
        'lifespan': duration_yaml(profile.lifespan.nanoseconds),
        'liveliness': profile.liveliness.short_key,
        'liveliness_lease_duration': duration_yaml(profile.liveliness_lease_duration.nanoseconds),
        'avoid_ros_namespace_conventions': profile.avoid_ros_namespace_conventions,
    }


def _values(**values: int) -> list[KeyValue]:
    return [KeyValue(key=key, value=str(value)) for key, value in values.items()]


def main() -> None:
    sys.exit(run(Recorder, 'recorder', DESCRIPTION, PARAMS))


if __name__ == '__main__':
    main()
