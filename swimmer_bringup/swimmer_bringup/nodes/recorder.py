"""Recorder node: every topic of the graph (or a list), raw CDR, into an MCAP recording.

Topics are found by scanning the graph every discovery_period and joined as they appear,
with a QoS adapted to their publishers (rosbag2's rule): transient-local only when every
publisher offers it (the latched topics, /tf_static and the pool's walls, whose one message
was sent before the recorder joined; the data streams are volatile, so no history arrives in
a burst), reliable while every publisher offers reliable, and re-joined best-effort when a
best-effort publisher appears, so no publisher is ever left unrecorded; a deep queue. A
subscription callback takes everything DDS already holds for its topic and queues it for
the writer thread (mcap_writer.BackgroundWriter), so compression and the disk never hold up
reception. Log time is the receipt time; publish time is the
std_msgs/Header stamp, read from the CDR bytes, for types that start with one, else the
publisher's send time. The session description and the robot, servo and mocap configs go in
as metadata records 'session', 'robot', 'servos' and 'mocap' ({path, yaml}); a config not
given as a parameter is taken, when no robot config is given, from the running stack's nodes
(model, servo_driver, mocap_bridge) if they answer within config_wait: so a standalone
recording of a running session can be reported. The run's identity goes in
as 'run' (run_id, session, robot, namespace, domain_id).

SIGINT or SIGTERM: everything received is written and the file completed (summary,
indexes). A write that fails (disk full) ends the node at once with one line naming the file
and exit code 1, so a session stops instead of running on unrecorded. SIGKILL: every chunk
closed so far is on disk (chunks close at chunk_size bytes or chunk_duration seconds), and
swimmer_bringup.recover makes a complete file of it. /diagnostics reports per topic the
messages received, written and dropped; the log has a line per topic joined and the counts
at the end.
"""

import time
from pathlib import Path

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.expand_topic_name import expand_topic_name
from rclpy.node import Node
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.subscription import Subscription
from rclpy.topic_endpoint_info import TopicEndpointInfo
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from swimmer_bringup.recording.parameters import RecorderParams
from swimmer_model.recording.schema import (
    DefinitionNotFound,
    MessageDefinitions,
    adapted_qos,
    duration_yaml,
    header_stamp_ns,
    message_class,
    offered_qos_yaml,
)
from swimmer_model.recording.writer import BackgroundWriter, RecordingWriter, WriterOptions
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeFailed, NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.raw_take import take_waiting

DESCRIPTION = __doc__.split('\n\n')[0]
PARAMS = param_specs(RecorderParams)
# Which running node's parameter holds each config when the recorder is not given it.
CONFIG_SOURCES = {
    'robot': (('model', 'robot_config'), ('mocap_bridge', 'robot_config')),
    'servos': (('servo_driver', 'calibration'),),
    'mocap': (('mocap_bridge', 'mocap_config'),),
}
NS_PER_S = 1_000_000_000
BYTES_PER_MB = 1_000_000
ERROR_CHECK_PERIOD = 0.1  # s between looks at the writer's error
DRAIN_LIMIT = 1000  # messages one callback takes before other callbacks get their turn


class _TopicRecording:
    """One recorded topic: its subscription, channel and count of messages received."""

    def __init__(self, writer: BackgroundWriter, channel_id: int, header_first: bool) -> None:
        self._put = writer.put
        self.channel_id = channel_id
        self._header_first = header_first
        self.subscription: Subscription | None = None
        self.received = 0
        self.publishers = 0  # publishers seen at the last look (the recorder re-checks QoS)

    def on_message(self, data: bytes, info: dict) -> None:
        """Keep this message and whatever else is already waiting (raw_take)."""
        self._keep(data, info)
        for taken in take_waiting(self.subscription, DRAIN_LIMIT):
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
        metadata = {name: _config_metadata(path) for name, path in self._config_files().items()}
        metadata['run'] = self._run_metadata(metadata)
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
        self.create_timer(ERROR_CHECK_PERIOD, self._check_writer)
        self.get_logger().info(
            f'recording to {writer.paths[0]}'
            + (' and further parts' if options.split else '')
            + f', {"every topic" if not self._wanted else ", ".join(sorted(self._wanted))}'
        )
        self._discover()

    def _run_metadata(self, metadata: dict[str, dict[str, str]]) -> dict[str, str]:
        """Who recorded: the run id, session and robot names, namespace and domain."""

        def name(record: str, section: str) -> str:
            document = yaml.safe_load(metadata.get(record, {}).get('yaml', '')) or {}
            return str((document.get(section) or {}).get('name', ''))

        return {
            'run_id': self._params['run_id'],
            'session': name('session', 'session'),
            'robot': name('robot', 'robot'),
            'namespace': self.get_namespace(),
            'domain_id': str(self.context.get_domain_id()),
        }

    def _check_writer(self) -> None:
        """A failed write ends the recorder: the session must not run on unrecorded."""
        error = self._writer.error
        if error:
            raise NodeFailed(f'recording stopped: {error}')

    def _config_files(self) -> dict[str, str]:
        """Metadata name -> config file: the parameters, else the running nodes' own."""
        p = self._params
        files = {
            'session': p['session_file'],
            'robot': p['robot_config'],
            'servos': p['servo_config'],
            'mocap': p['mocap_config'],
            'preflight': p['preflight_file'],
        }
        # A standalone recorder (no robot given) asks the running stack for its configs.
        missing = [name for name in CONFIG_SOURCES if not files[name]]
        if not files['robot'] and p['config_wait'] > 0:
            for name, path in self._configs_from_nodes(missing, p['config_wait']).items():
                self.get_logger().info(f'metadata {name!r}: {path} (from the running nodes)')
                files[name] = path
        return {name: path for name, path in files.items() if path}

    def _configs_from_nodes(self, names: list[str], wait: float) -> dict[str, str]:
        """The config paths the running nodes were started with, asked over their
        parameter services (each node at most `wait` seconds)."""
        found: dict[str, str] = {}
        deadline = time.monotonic() + wait
        for name in names:
            for node, parameter in CONFIG_SOURCES[name]:
                client = AsyncParameterClient(self, node)
                ready = client.wait_for_services(max(deadline - time.monotonic(), 0.0))
                if not ready:
                    continue
                future = client.get_parameters([parameter])
                rclpy.spin_until_future_complete(self, future, timeout_sec=wait)
                values = future.result().values if future.done() and future.result() else []
                if values and values[0].string_value:
                    found[name] = values[0].string_value
                    break
        return found

    def _full_name(self, topic: str) -> str:
        try:
            return expand_topic_name(topic, self.get_name(), self.get_namespace())
        except ValueError as error:
            raise NodeStartError(f'topics: {topic!r} is not a topic name: {error}') from None

    def _discover(self) -> None:
        for name, types in self.get_topic_names_and_types():
            if name in self._topics:
                self._adapt(name)
                continue
            if name in self._refused:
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
        self._topics[name] = topic
        self._subscribe(name, msg_type, reliability, durability)
        self.get_logger().info(f'recording {name} [{type_name}] ({reliability}, {durability})')

    def _subscribe(
        self, name: str, msg_type: type, reliability: str, durability: str = 'volatile'
    ) -> None:
        topic = self._topics[name]
        qos = QoSProfile(
            depth=self._params['qos_depth'],
            reliability=ReliabilityPolicy[reliability.upper()],
            durability=DurabilityPolicy[durability.upper()],
        )
        topic.subscription = self.create_subscription(
            msg_type, name, topic.on_message, qos, raw=True
        )

    def _adapt(self, name: str) -> None:
        """Re-join a topic best-effort when a best-effort publisher appeared on it (a reliable
        reader does not match one); the messages of the others are still taken."""
        topic = self._topics[name]
        if topic.subscription.qos_profile.reliability != ReliabilityPolicy.RELIABLE:
            return
        count = self.count_publishers(name)
        if count == topic.publishers:
            return  # nobody joined or left since the last look
        topic.publishers = count
        publishers = self.get_publishers_info_by_topic(name)
        if all(p.qos_profile.reliability == ReliabilityPolicy.RELIABLE for p in publishers):
            return
        msg_type = topic.subscription.msg_type
        self.destroy_subscription(topic.subscription)
        self._subscribe(name, msg_type, 'best_effort')
        self.get_logger().warning(f'{name}: a best-effort publisher joined: recording best-effort')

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
            name=self.get_fully_qualified_name(),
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
                name=f'{self.get_fully_qualified_name()}: {name}',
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
        writer.close()  # after a write error the file is left as it is, for recover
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
    exit_now(run(Recorder, 'recorder', DESCRIPTION, PARAMS))


if __name__ == '__main__':
    main()
