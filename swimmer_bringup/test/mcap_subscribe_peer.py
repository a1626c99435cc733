"""A subscriber process for the replay tests: what arrives, when, byte for byte.

    python mcap_subscribe_peer.py OUT [--until N] TOPIC=pkg/msg/Type ...

subscribes (raw, reliable) to each TOPIC and to /clock and prints READY. On SIGINT, or
once N messages have arrived, it writes OUT as JSON: {"messages": {topic: [[received_ns,
hex], ...]}, "clock": [[received_ns, clock_ns], ...]}, received_ns being the DDS receive
time of each message, and prints the count and the publishers of each topic.
"""

import argparse
import json
import signal
import threading

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rosgraph_msgs.msg import Clock

from swimmer_model.recording.message_schemas import message_class
from swimmer_model.units import NS_PER_S


class Receiver(Node):
    """Keeps every message of its topics with its receive time."""

    def __init__(self, topics: dict[str, type]) -> None:
        super().__init__('mcap_subscribe_peer')
        qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.messages: dict[str, list] = {topic: [] for topic in topics}
        self.clock: list = []
        for topic, cls in topics.items():
            self.create_subscription(cls, topic, self._keeper(topic), qos, raw=True)
        self.create_subscription(Clock, '/clock', self._on_clock, qos)

    def count(self) -> int:
        return sum(len(kept) for kept in self.messages.values())

    def _keeper(self, topic: str):
        kept = self.messages[topic]

        def keep(data: bytes, info: dict) -> None:
            kept.append([info['received_timestamp'], data.hex()])

        return keep

    def _on_clock(self, message: Clock, info: dict) -> None:
        stamp = message.clock.sec * NS_PER_S + message.clock.nanosec
        self.clock.append([info['received_timestamp'], stamp])


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument('out')
    parser.add_argument('--until', type=int, help='stop after this many messages')
    parser.add_argument('topics', nargs='+', metavar='TOPIC=TYPE')
    args = parser.parse_args()
    topics = dict(arg.split('=', 1) for arg in args.topics)
    stop = threading.Event()
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    node = Receiver({topic: message_class(kind) for topic, kind in topics.items()})
    executor = SingleThreadedExecutor()
    executor.add_node(node)
    print('READY', flush=True)
    while not stop.is_set() and (args.until is None or node.count() < args.until):
        executor.spin_once(timeout_sec=0.05)
    with open(args.out, 'w') as stream:
        json.dump({'messages': node.messages, 'clock': node.clock}, stream)
    print(
        {topic: (len(kept), node.count_publishers(topic)) for topic, kept in node.messages.items()},
        flush=True,
    )
    node.destroy_node()
    rclpy.try_shutdown()


if __name__ == '__main__':
    main()
