"""A publisher process for the recorder tests: known messages at known rates.

    python mcap_publish_peer.py PREFIX DURATION [LATE_AFTER]

publishes for DURATION seconds PREFIX/state (SwimmerState, 100 Hz), PREFIX/setpoints
(JointSetpoints, 50 Hz) and, from LATE_AFTER seconds on (if given), PREFIX/late (LinkPose, a
custom type without header, 20 Hz) on a publisher created only then. Each topic waits for a
subscriber before its first message, so every message sent is one the recorder could have
kept; the seconds count from the first two subscriptions. Message i of each topic is
message(topic, i). Then prints the counts sent as one JSON line and idles, keeping its
publishers, until SIGINT.
"""

import json
import signal
import sys
import time

import rclpy
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from ros_probe import wait_until
from swimmer_msgs.msg import JointSetpoints, LinkPose, SwimmerState

RATES = {'state': 100.0, 'setpoints': 50.0, 'late': 20.0}
MATCH_TIMEOUT = 20.0  # s to wait for the recorder to subscribe
LINKS = 5


def message(topic: str, i: int):
    """Message i of a topic: every field set from i, so a test can rebuild it."""
    if topic == 'state':
        msg = SwimmerState(frame_number=i, valid=i % 2 == 0, latency=i * 1e-4)
        msg.header.stamp.sec, msg.header.stamp.nanosec = 1000 + i // 100, (i % 100) * 10_000_000
        msg.header.frame_id = 'pool'
        msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta = i * 1e-3, -i * 1e-3, i * 1e-2
        msg.joint_names = [f'joint_{k}' for k in range(1, LINKS)]
        msg.joint_angles = [i * 1e-2 + k for k in range(LINKS - 1)]
        msg.joint_rates = [-i * 1e-2 - k for k in range(LINKS - 1)]
        msg.links = [
            LinkPose(x=float(k), y=i * 1e-3, yaw=0.1 * k, valid=True) for k in range(LINKS)
        ]
        msg.links_raw = list(msg.links)
        return msg
    if topic == 'setpoints':
        msg = JointSetpoints(cycle=i, phase=(i % 50) * 0.1, gait_id='g1', state=2)
        msg.header.stamp.sec, msg.header.stamp.nanosec = 2000 + i // 50, (i % 50) * 20_000_000
        msg.name = [f'joint_{k}' for k in range(1, LINKS)]
        msg.position = [i * 1e-3 * k for k in range(LINKS - 1)]
        msg.velocity = [0.5] * (LINKS - 1)
        return msg
    return LinkPose(x=float(i), y=2.0 * i, yaw=0.5, valid=i % 3 == 0)


def main() -> int:
    prefix, duration = sys.argv[1], float(sys.argv[2])
    late_after = float(sys.argv[3]) if len(sys.argv) > 3 else None
    rclpy.init()
    node = Node('mcap_publish_peer')
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    types = {'state': SwimmerState, 'setpoints': JointSetpoints, 'late': LinkPose}
    sent = dict.fromkeys(RATES if late_after is not None else ('state', 'setpoints'), 0)
    publishers: dict = {}

    def join(topic: str) -> bool:
        publishers[topic] = node.create_publisher(types[topic], f'{prefix}/{topic}', qos)
        if wait_for_subscriber(publishers[topic]):
            return True
        print(f'no subscriber on {prefix}/{topic}', file=sys.stderr, flush=True)
        return False

    # DURATION and LATE_AFTER count from the recorder's first subscriptions: on a loaded
    # machine it can take longer than DURATION to join.
    if not all(join(topic) for topic in ('state', 'setpoints')):
        return 2
    start = time.monotonic()
    first = dict.fromkeys(publishers, 0.0)
    while (now := time.monotonic() - start) < duration:
        for topic in sent:
            if topic not in publishers and now >= late_after:
                if not join(topic):
                    return 2
                first[topic] = now = time.monotonic() - start
            if topic in publishers:
                due = int((now - first[topic]) * RATES[topic]) + 1
                while sent[topic] < due:
                    publishers[topic].publish(message(topic, sent[topic]))
                    sent[topic] += 1
        time.sleep(0.002)
    print(json.dumps({f'{prefix}/{topic}': n for topic, n in sent.items()}), flush=True)
    signal.sigwait({signal.SIGINT})
    node.destroy_node()
    rclpy.try_shutdown()
    return 0


def wait_for_subscriber(publisher) -> bool:
    try:
        wait_until(publisher.get_subscription_count, 'a subscriber', MATCH_TIMEOUT)
    except TimeoutError:
        return False
    return True


if __name__ == '__main__':
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    sys.exit(main())
