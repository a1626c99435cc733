"""mocap_bridge node: OptiTrack rigid bodies in, the swimmer's state in the pool frame out.

Input is NatNet from Motive (received on a thread of its own, each frame stamped with its
receipt time on the node clock) or per-link PoseStamped topics of another mocap driver.
Publishes swimmer_msgs/SwimmerState on state, sensor_msgs/JointState on joint_states
(tracked joints only), each tracked link's smoothed planar pose on links/<link name> (names
relative to the node's namespace), and diagnostics on /diagnostics.

No frame can stop or poison it: NatNet frames with a bad wire value are dropped and counted
by reason (mocap.frame_check), a link whose yaw jumps beyond max_yaw_rate or does not fit
its neighbours (joint positions and limits: a flipped marker set) is untracked for that
frame, a frame whose handling fails is counted and logged (mocap.bridge), and a failure of
the input path is reported at ERROR on /diagnostics while the input restarts by itself.
"""

import logging

from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PoseStamped
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from swimmer_msgs.msg import SwimmerState

from swimmer_driver.mocap.bridge import BridgeCore, joint_reading, link_poses_out, natnet_config
from swimmer_driver.mocap.mapping import load_mocap
from swimmer_driver.mocap.natnet_input import FrameConverter, NatNetInput
from swimmer_driver.mocap.parameters import INPUTS, MocapBridgeParams
from swimmer_driver.mocap.pose_sync import PoseFrameAssembler
from swimmer_driver.mocap.pose_topics import topic_names
from swimmer_driver.mocap.tracker import MocapSample, TrackedState
from swimmer_driver.nodes.mocap_messages import (
    diagnostic_status,
    joint_state,
    pose_stamped,
    state_message,
)
from swimmer_driver.nodes.pose_topics_input import PoseTopicsInput
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import DATA_QOS
from swimmer_model.ros.stamps import ns_stamp

PARAMS = param_specs(MocapBridgeParams)
DIAGNOSTICS_QOS = 10


class MocapBridge(Node):
    """Feeds input samples through mocap.bridge.BridgeCore and publishes what it measures."""

    def __init__(self) -> None:
        super().__init__('mocap_bridge')
        self.values = v = declare(self, PARAMS)
        try:
            self.robot = load_robot(v['robot_config'])
            self.mapping = load_mocap(v['mocap_config'], self.robot.swimmer.n_links)
        except ConfigError as error:
            raise NodeStartError(error) from None
        self.core = BridgeCore(self.robot, v['smoothing_window'], v['max_yaw_rate'], self._now_ns)
        self.state_pub = self.create_publisher(SwimmerState, names.STATE, DATA_QOS)
        self.joints_pub = self.create_publisher(JointState, names.JOINT_STATES, DATA_QOS)
        self.link_pubs = [
            self.create_publisher(PoseStamped, names.LINK_POSE.format(name=name), DATA_QOS)
            for name in self.robot.link_names
        ]
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, names.DIAGNOSTICS, DIAGNOSTICS_QOS
        )
        self.input = self._make_input()
        try:
            self.input.start()
        except OSError as error:
            raise NodeStartError(f'cannot open the NatNet sockets: {error}') from None
        self.create_timer(v['diagnostics_period'], self.on_diagnostics)
        self.get_logger().info(
            f'{v["input"]} input, {self.robot.swimmer.n_links} links, '
            f'smoothing window {v["smoothing_window"]}'
        )

    def _now_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def _make_input(self) -> NatNetInput | PoseTopicsInput:
        values, n_links = self.values, self.robot.swimmer.n_links
        if values['input'] == 'natnet':
            converter = FrameConverter(self.mapping, n_links)
            return NatNetInput(natnet_config(values), converter, self.on_sample, self._now_ns)
        if values['input'] == 'pose_topics':
            pattern = values['pose_topic_pattern']
            try:
                topics = topic_names(pattern, self.mapping.names())
            except ValueError as error:
                raise NodeStartError(error) from None
            assembler = PoseFrameAssembler(
                n_links, values['sync_tolerance'], values['sync_timeout']
            )
            try:
                return PoseTopicsInput(self, topics, assembler, self.on_sample)
            except InvalidTopicNameException as error:
                raise NodeStartError(f'pose_topic_pattern {pattern!r}: {error}') from None
        raise NodeStartError(f'input {values["input"]!r} is not one of {", ".join(INPUTS)}')

    def on_sample(self, sample: MocapSample, stamp_ns: int) -> None:
        """Track one frame and publish it (from the input's thread or the executor's)."""
        if not self.context.ok():
            return  # shutting down: the publishers are going away
        header = Header(stamp=ns_stamp(stamp_ns, TimeMsg), frame_id=self.values['frame_id'])
        failure = self.core.handle(sample, stamp_ns, lambda state: self._publish(state, header))
        if failure is not None:
            self.get_logger().error(failure)

    def _publish(self, state: TrackedState, header: Header) -> None:
        self.state_pub.publish(state_message(state, header, list(self.robot.joint_names)))
        joints = joint_reading(state, self.robot.joint_names)
        if joints is not None:
            self.joints_pub.publish(joint_state(joints, header))
        for link in link_poses_out(state):
            self.link_pubs[link.link].publish(pose_stamped(link, header))

    def on_diagnostics(self) -> None:
        report = self.core.report(self.input.status(), self.input.counters())
        name = f'{self.get_fully_qualified_name()}: mocap tracking'
        status = diagnostic_status(report, name, self.values['input'])
        self.diagnostics_pub.publish(
            DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()), status=[status])
        )

    def shutdown(self) -> None:
        self.input.stop()
        print(
            f'mocap_bridge: published {self.core.published} messages on '
            f'{self.state_pub.topic_name}',
            flush=True,
        )


def main() -> None:
    logging.basicConfig(level=logging.INFO, format='[%(levelname)s] [%(name)s]: %(message)s')
    exit_now(run(MocapBridge, 'mocap_bridge', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
