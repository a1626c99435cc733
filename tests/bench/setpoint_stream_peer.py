"""Setpoint publisher for the command-path benchmark: distinct positions, publish time stamped.

    python setpoint_stream_peer.py RATE DURATION SUBSCRIBERS

Waits until SUBSCRIBERS subscriptions match, then publishes /swimmer/joint_setpoints at RATE
Hz for DURATION s on absolute deadlines: joint_1 walks a triangle wave in STEP-radian steps
(each setpoint differs from the last by more than one channel count and by less than one
frame's rate limit), joint_2 mirrors it. header.stamp is the system time just before
publish(). Prints `DONE N` with the count published.
"""

import sys
import time

from ros_probe import RosProbe, wait_until
from swimmer_msgs.msg import JointSetpoints

from swimmer_model.ros.qos import DATA_QOS

STEP = 0.01  # [rad] = 5.9 channel counts; a frame may move 6 rad/s * 11 ms = 0.066 rad
SPAN = 0.5  # [rad] the triangle's half height
JOINTS = ['joint_1', 'joint_2']
MATCH_TIMEOUT = 20.0  # [s]


def triangle(k: int) -> float:
    """The k-th position of a triangle wave between -SPAN and +SPAN [rad], from 0 rad (the
    neutral pose the driver starts at, so the first setpoint is one step away too)."""
    steps = round(2 * SPAN / STEP)
    i = (k + steps // 2) % (2 * steps)
    return -SPAN + STEP * (i if i <= steps else 2 * steps - i)


def main() -> None:
    rate, duration, subscribers = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
    probe = RosProbe('setpoint_stream_peer')
    node = probe.node
    # The gait generator's QoS, so this process's transient-local listener matches too.
    pub = node.create_publisher(JointSetpoints, '/swimmer/joint_setpoints', DATA_QOS)
    try:
        wait_until(
            lambda: pub.get_subscription_count() >= subscribers, 'subscribers', MATCH_TIMEOUT
        )
    except TimeoutError:
        sys.exit(f'only {pub.get_subscription_count()} of {subscribers} subscribers')
    time.sleep(0.5)  # let both ends finish matching before the clock starts
    clock = node.get_clock()
    count = round(rate * duration)
    start = time.monotonic()
    for k in range(count):
        time.sleep(max(0.0, start + k / rate - time.monotonic()))
        position = triangle(k)
        msg = JointSetpoints(name=JOINTS, position=[position, -position])
        msg.header.stamp = clock.now().to_msg()
        pub.publish(msg)
    time.sleep(0.2)  # reliable delivery of the last ones before the node goes
    print(f'DONE {count}', flush=True)
    probe.close()


if __name__ == '__main__':
    main()
