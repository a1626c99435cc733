"""Replay node: republishes a recording's messages with their recorded timing, and /clock.

Messages go out as the recorded CDR bytes, in log-time order, each at its recorded offset
from the first divided by rate (replay_timing), on the recorded topics or their remapped
names, with a QoS adapted to the recorded publishers. /clock (rosgraph_msgs/Clock) carries
the recording time, so nodes with use_sim_time follow the recording. It exits when done,
unless loop is set. A file left by a killed recorder replays its complete chunks.
"""

import sys
import threading
import time
from collections import Counter

from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.publisher import Publisher
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from swimmer_bringup.recording.replay_timing import Player
from swimmer_model.recording.reader import Recording, RecordingError
from swimmer_model.recording.schema import DefinitionNotFound, adapted_qos, message_class
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import ParamSpec, declare

DESCRIPTION = __doc__.split('\n\n')[0]
PARAMS = (
    ParamSpec(
        'file', '', 'recording to replay: an .mcap file or the name of a split one', read_only=True
    ),
    ParamSpec('rate', 1.0, 'playback speed factor', 0.01, 1000.0, read_only=True),
    ParamSpec('loop', False, 'start over at the end, until stopped', read_only=True),
    ParamSpec('start_offset', 0.0, 's into the recording to start at', 0.0, 1e9, read_only=True),
    ParamSpec('topics', [''], "recorded topics to replay, [''] = all", read_only=True),
    ParamSpec(
        'remap',
        [''],
        "FROM:=TO renames of replayed topics, e.g. ['/a:=/replayed/a']",
        read_only=True,
    ),
    ParamSpec(
        'clock_frequency', 100.0, 'Hz of /clock, 0 = no /clock', 0.0, 10000.0, read_only=True
    ),
    ParamSpec(
        'wait_for_subscribers',
        0,
        'before starting, wait until every replayed topic has this many subscribers',
        0,
        1000,
        read_only=True,
    ),
    ParamSpec(
        'delay',
        0.0,
        's to wait before the first message (after the subscribers)',
        0.0,
        3600.0,
        read_only=True,
    ),
    ParamSpec('qos_depth', 1000, 'publisher queue depth per topic', 1, 100000, read_only=True),
)
CLOCK_TOPIC = '/clock'
NS_PER_S = 1_000_000_000
ACK_TIMEOUT = 5.0  # s for subscribers to acknowledge the last messages before exiting
SUBSCRIBER_POLL = 0.05  # s between checks for subscribers


class Replay(Node):
    """Plays one recording on its own thread; the executor only ends the node when done."""

    def __init__(self) -> None:
        super().__init__('replay')
        self._params = p = declare(self, PARAMS)
        if not p['file']:
            raise NodeStartError('no recording given: set file:=PATH')
        try:
            self._recording = Recording(p['file'])
            first = self._recording.start_time()
        except RecordingError as error:
            raise NodeStartError(str(error)) from None
        if first is None:
            raise NodeStartError(f'{p["file"]}: no messages')
        if not self._recording.complete:
            self.get_logger().warning(
                f'{p["file"]}: no summary (the recorder was killed?): replaying its complete chunks'
            )
        self._start_time = first + round(p['start_offset'] * NS_PER_S)
        self._outputs = self._make_publishers(self._topics(), _remapping(p['remap']))
        self._clock_out = (
            self.create_publisher(Clock, CLOCK_TOPIC, 10) if p['clock_frequency'] > 0 else None
        )
        self.published: Counter[str] = Counter()
        self._failure: str | None = None
        self._stop = threading.Event()
        self._done = self.create_guard_condition(self._end)
        self._thread = threading.Thread(target=self._play, name='replay', daemon=True)
        self._thread.start()

    def _topics(self) -> list[str]:
        """The recorded topics to replay (the recorded /clock not, when publishing our own)."""
        recorded = self._recording.topics
        asked = [topic for topic in self._params['topics'] if topic]
        missing = [topic for topic in asked if topic not in recorded]
        if missing:
            raise NodeStartError(f'not in the recording: {", ".join(missing)}')
        topics = asked or sorted(recorded)
        if self._params['clock_frequency'] > 0 and CLOCK_TOPIC in topics:
            self.get_logger().info('not replaying the recorded /clock: publishing our own')
            topics.remove(CLOCK_TOPIC)
        if not topics:
            raise NodeStartError('no topics to replay')
        return topics

    def _make_publishers(self, topics: list[str], remap: dict[str, str]) -> dict[str, Publisher]:
        recorded = self._recording.topics
        classes, unknown = {}, []
        for topic in topics:
            try:
                classes[topic] = message_class(recorded[topic].type_name)
            except (ImportError, AttributeError, DefinitionNotFound):
                unknown.append(f'{topic} [{recorded[topic].type_name or "no type"}]')
        if unknown:
            raise NodeStartError(
                f'message types not installed: {", ".join(unknown)} '
                '(leave them out with topics:=[...])'
            )
        publishers = {}
        for topic in topics:
            reliability, durability = adapted_qos(recorded[topic].offered_qos)
            qos = QoSProfile(
                depth=self._params['qos_depth'],
                reliability=ReliabilityPolicy[reliability.upper()],
                durability=DurabilityPolicy[durability.upper()],
            )
            publishers[topic] = self.create_publisher(classes[topic], remap.get(topic, topic), qos)
        return publishers

    def _play(self) -> None:
        """The playing thread: play, then have the executor end the node."""
        try:
            self._play_all()
        except RecordingError as error:
            self._failure = str(error)
        self._done.trigger()

    def _play_all(self) -> None:
        p = self._params
        if not self._wait_for_subscribers() or self._stop.wait(p['delay']):
            return
        period = round(NS_PER_S / p['clock_frequency']) if self._clock_out else 0
        player = Player(p['rate'], period, self._stop)
        started, count, passes = time.monotonic(), 0, 0
        while not self._stop.is_set() and (passes == 0 or p['loop']):
            count += player.play(
                self._messages(), self._publish, self._publish_clock if self._clock_out else None
            )
            passes += 1
        print(
            f'{self.get_name()}: replayed {count} messages ({passes} passes) in '
            f'{time.monotonic() - started:.3f} s at rate {p["rate"]}, the latest '
            f'{player.max_lateness_ns * 1e-6:.3f} ms after its time',
            flush=True,
        )
        for publisher in self._outputs.values():
            if not self._stop.is_set():
                publisher.wait_for_all_acked(Duration(seconds=ACK_TIMEOUT))

    def _wait_for_subscribers(self) -> bool:
        wanted = self._params['wait_for_subscribers']
        if wanted:
            self.get_logger().info(f'waiting for {wanted} subscriber(s) on every topic')
        while not all(
            publisher.get_subscription_count() >= wanted for publisher in self._outputs.values()
        ):
            if self._stop.wait(SUBSCRIBER_POLL):
                return False
        return True

    def _messages(self):
        for _, channel, message in self._recording.messages(list(self._outputs), self._start_time):
            yield channel.topic, message.log_time, message.data

    def _publish(self, topic: str, data: bytes) -> None:
        self._outputs[topic].publish(data)
        self.published[topic] += 1

    def _publish_clock(self, recording_time: int) -> None:
        message = Clock()
        message.clock.sec, message.clock.nanosec = divmod(recording_time, NS_PER_S)
        self._clock_out.publish(message)

    def _end(self) -> None:
        """In the executor, once playing ended: exit, with the failure if there was one."""
        if self._failure is not None:
            raise NodeStartError(self._failure)  # run() reports it in one line, exit 1
        self.context.try_shutdown()

    def shutdown(self) -> None:
        """Stop playing; print what was published per topic."""
        self._stop.set()
        self._thread.join()
        for topic, publisher in sorted(self._outputs.items()):
            print(
                f'{self.get_name()}: published {self.published[topic]} messages on '
                f'{publisher.topic_name}'
            )
        sys.stdout.flush()


def _remapping(items: list[str]) -> dict[str, str]:
    """FROM:=TO items as a dict."""
    remap = {}
    for item in filter(None, items):
        source, separator, target = item.partition(':=')
        if not (separator and source and target):
            raise NodeStartError(f'remap: {item!r} is not FROM:=TO')
        remap[source] = target
    return remap


def main() -> None:
    exit_now(run(Replay, 'replay', DESCRIPTION, PARAMS))


if __name__ == '__main__':
    main()
