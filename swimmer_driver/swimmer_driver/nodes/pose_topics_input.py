"""Mocap input from an existing ROS mocap driver: one geometry_msgs/PoseStamped topic per
rigid body (e.g. /vrpn_client_node/{name}/pose), already in a z-up frame.

The subscriptions of mocap.pose_topics.PoseTopics, which groups the poses into frames.
"""

from __future__ import annotations

from functools import partial

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time

from swimmer_driver.mocap.diagnostics import InputCounters
from swimmer_driver.mocap.pose_sync import PoseFrameAssembler
from swimmer_driver.mocap.pose_topics import PoseTopics
from swimmer_driver.mocap.tracker import SampleSink

# Best effort takes reliable and best-effort publishers alike; the queue rides out an executor
# stall of half a second at 100 Hz.
POSE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)


class PoseTopicsInput:
    """Subscribes to each rigid body's pose topic; hands complete frames to `sink`."""

    def __init__(
        self,
        node: Node,
        topics: tuple[str, ...],
        assembler: PoseFrameAssembler,
        sink: SampleSink,
    ) -> None:
        self.core = PoseTopics(topics, assembler, sink)
        self.topics = topics
        for link, topic in enumerate(topics):
            node.create_subscription(PoseStamped, topic, partial(self._on_pose, link), POSE_QOS)

    def start(self) -> None:
        """Nothing to start: the subscriptions deliver on the node's executor."""

    def stop(self) -> None:
        """Nothing to stop: the subscriptions end with the node."""

    def status(self) -> dict[str, str]:
        """Input counters for diagnostics."""
        return self.core.status()

    def counters(self) -> InputCounters:
        """Totals for the bridge's health report: poses that held no usable number."""
        return self.core.counters()

    def _on_pose(self, link: int, msg: PoseStamped) -> None:
        p, o = msg.pose.position, msg.pose.orientation
        stamp_ns = Time.from_msg(msg.header.stamp).nanoseconds
        self.core.add(link, stamp_ns, (p.x, p.y, p.z), (o.x, o.y, o.z, o.w))
