"""Mocap input from an existing ROS mocap driver: one geometry_msgs/PoseStamped topic per
rigid body (e.g. /vrpn_client_node/{name}/pose), already in a z-up frame.

Poses are grouped into frames by stamp (pose_sync.PoseFrameAssembler); a frame keeps the
driver's stamp, which is already ROS time.
"""

from __future__ import annotations

from functools import partial

from geometry_msgs.msg import PoseStamped
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rclpy.time import Time

from swimmer_driver.mocap.diagnostics import InputCounters
from swimmer_driver.mocap.planar import planar_pose
from swimmer_driver.mocap.pose_sync import PoseFrameAssembler
from swimmer_driver.mocap.tracker import SampleSink

UP_AXIS = 'z'
# Best effort takes reliable and best-effort publishers alike; the queue rides out an executor
# stall of half a second at 100 Hz.
POSE_QOS = QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT)


class PoseTopicsInput:
    """Subscribes to each rigid body's pose topic; hands complete frames to `sink`."""

    def __init__(
        self,
        node: Node,
        names: tuple[str, ...],
        pattern: str,
        assembler: PoseFrameAssembler,
        sink: SampleSink,
    ) -> None:
        self.topics = tuple(pattern.format(name=name) for name in names)
        self._assembler = assembler
        self._sink = sink
        self.unusable = 0  # poses with a NaN, infinite or out-of-range number
        for link, topic in enumerate(self.topics):
            node.create_subscription(PoseStamped, topic, partial(self._on_pose, link), POSE_QOS)

    def start(self) -> None:
        """Nothing to start: the subscriptions deliver on the node's executor."""

    def stop(self) -> None:
        """Nothing to stop: the subscriptions end with the node."""

    def status(self) -> dict[str, str]:
        """Input counters for diagnostics."""
        stats = self._assembler.stats
        return {
            'input': 'pose_topics',
            'topics': ' '.join(self.topics),
            'incomplete frames': str(stats.incomplete),
            'late poses': str(stats.late),
            'unusable poses': str(self.unusable),
        }

    def counters(self) -> InputCounters:
        """Totals for the bridge's health report: poses that held no usable number."""
        return InputCounters(rejected=self.unusable)

    def _on_pose(self, link: int, msg: PoseStamped) -> None:
        position, orientation = msg.pose.position, msg.pose.orientation
        pose = planar_pose(
            (position.x, position.y, position.z),
            (orientation.x, orientation.y, orientation.z, orientation.w),
            UP_AXIS,
        )
        self.unusable += pose is None
        stamp_ns = Time.from_msg(msg.header.stamp).nanoseconds
        for sample, frame_stamp_ns in self._assembler.add(link, stamp_ns, pose):
            self._sink(sample, frame_stamp_ns)
