"""mocap_bridge node: OptiTrack rigid bodies in, the swimmer's state in the pool frame out.

Input is NatNet from Motive (received on a thread of its own, each frame stamped with its
receipt time on the node clock) or per-link PoseStamped topics of another mocap driver.
Publishes swimmer_msgs/SwimmerState on state, sensor_msgs/JointState on joint_states
(tracked joints only), each tracked link's smoothed planar pose on links/<link name> (names
relative to the node's namespace), and diagnostics on /diagnostics.

No frame can stop or poison it: NatNet frames with a bad wire value are dropped and counted
by reason (mocap.frame_check), a link whose yaw jumps beyond max_yaw_rate or puts a joint
beyond the robot's limits (a flipped marker set) is untracked for that frame, a frame whose
handling fails is counted and logged, and a failure of the input path is reported at ERROR
on /diagnostics while the input restarts by itself.
"""

import logging

import numpy as np
from builtin_interfaces.msg import Time as TimeMsg
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose2D, PoseStamped, Twist
from rclpy.exceptions import InvalidTopicNameException
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from swimmer_msgs.msg import LinkPose, SwimmerState

from swimmer_driver.mocap.diagnostics import BridgeHealth
from swimmer_driver.mocap.mapping import load_mocap
from swimmer_driver.mocap.natnet_input import FrameConverter, NatNetInput
from swimmer_driver.mocap.parameters import INPUTS, MocapBridgeParams
from swimmer_driver.mocap.planar import yaw_quaternion
from swimmer_driver.mocap.pose_sync import PoseFrameAssembler
from swimmer_driver.mocap.tracker import NS_PER_S, MocapSample, SwimmerTracker, TrackedState
from swimmer_driver.natnet.client import ClientConfig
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
STATE_TOPIC = names.STATE
JOINT_STATES_TOPIC = names.JOINT_STATES
LINK_TOPIC = names.LINK_POSE
DIAGNOSTICS_TOPIC = names.DIAGNOSTICS
DIAGNOSTICS_QOS = 10


class MocapBridge(Node):
    """Feeds input samples through a SwimmerTracker and publishes what it measures."""

    def __init__(self) -> None:
        super().__init__('mocap_bridge')
        self.values = declare(self, PARAMS)
        try:
            self.robot = load_robot(self.values['robot_config'])
            self.mapping = load_mocap(self.values['mocap_config'], self.robot.swimmer.n_links)
        except ConfigError as error:
            raise NodeStartError(error) from None
        swimmer = self.robot.swimmer
        self.tracker = SwimmerTracker(
            swimmer.n_links,
            swimmer.base_link,
            self.values['smoothing_window'],
            self.values['max_yaw_rate'],
            (self.robot.lower, self.robot.upper),
        )
        self.health = BridgeHealth(self.robot.link_names)
        self.published = 0
        self.unhandled = 0  # samples whose tracking or publishing raised
        self.state_pub = self.create_publisher(SwimmerState, STATE_TOPIC, DATA_QOS)
        self.joints_pub = self.create_publisher(JointState, JOINT_STATES_TOPIC, DATA_QOS)
        self.link_pubs = [
            self.create_publisher(PoseStamped, LINK_TOPIC.format(name=name), DATA_QOS)
            for name in self.robot.link_names
        ]
        self.diagnostics_pub = self.create_publisher(
            DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS
        )
        self.input = self._make_input()
        try:
            self.input.start()
        except OSError as error:
            raise NodeStartError(f'cannot open the NatNet sockets: {error}') from None
        self.create_timer(self.values['diagnostics_period'], self.on_diagnostics)
        self.get_logger().info(
            f'{self.values["input"]} input, {swimmer.n_links} links, '
            f'smoothing window {self.values["smoothing_window"]}'
        )

    def _make_input(self) -> NatNetInput | PoseTopicsInput:
        values, n_links = self.values, self.robot.swimmer.n_links
        if values['input'] == 'natnet':
            config = ClientConfig(
                server_address=values['server_address'],
                command_port=values['command_port'],
                data_port=values['data_port'],
                multicast=bool(values['multicast_address']),
                multicast_group=values['multicast_address'] or ClientConfig.multicast_group,
                local_address=values['local_address'],
            )
            return NatNetInput(
                config,
                FrameConverter(self.mapping, n_links),
                self.on_sample,
                lambda: self.get_clock().now().nanoseconds,
            )
        if values['input'] == 'pose_topics':
            pattern = values['pose_topic_pattern']
            try:
                names = self.mapping.names()
            except ValueError as error:
                raise NodeStartError(error) from None
            try:
                pattern.format(name='')
            except (KeyError, IndexError, ValueError):
                raise NodeStartError(
                    f'pose_topic_pattern {pattern!r}: only {{name}} may be substituted'
                ) from None
            assembler = PoseFrameAssembler(
                n_links, values['sync_tolerance'], values['sync_timeout']
            )
            try:
                return PoseTopicsInput(self, names, pattern, assembler, self.on_sample)
            except InvalidTopicNameException as error:
                raise NodeStartError(f'pose_topic_pattern {pattern!r}: {error}') from None
        raise NodeStartError(f'input {values["input"]!r} is not one of {", ".join(INPUTS)}')

    def on_sample(self, sample: MocapSample, stamp_ns: int) -> None:
        """Track one frame and publish it (from the input's thread or the executor's)."""
        if not self.context.ok():
            return  # shutting down: the publishers are going away
        try:
            self._track(sample, stamp_ns)
        except Exception as error:  # one sample must not stop the input that delivered it
            self.unhandled += 1
            self.get_logger().error(
                f'frame {sample.frame_number} not handled: {type(error).__name__}: {error}'
            )

    def _track(self, sample: MocapSample, stamp_ns: int) -> None:
        state = self.tracker.update(sample)
        header = Header(
            stamp=ns_stamp(stamp_ns, TimeMsg),
            frame_id=self.values['frame_id'],
        )
        self.state_pub.publish(state_message(state, header, list(self.robot.joint_names)))
        self._publish_joints(state, header)
        self._publish_links(state, header)
        self.published += 1
        self.health.record(state, (self.get_clock().now().nanoseconds - stamp_ns) / NS_PER_S)

    def _publish_joints(self, state: TrackedState, header: Header) -> None:
        tracked = np.flatnonzero(np.isfinite(state.joint_angles) & np.isfinite(state.joint_rates))
        if tracked.size:
            self.joints_pub.publish(
                JointState(
                    header=header,
                    name=[self.robot.joint_names[j] for j in tracked],
                    position=state.joint_angles[tracked].tolist(),
                    velocity=state.joint_rates[tracked].tolist(),
                )
            )

    def _publish_links(self, state: TrackedState, header: Header) -> None:
        for pub, (x, y, yaw), valid in zip(
            self.link_pubs, state.links.tolist(), state.link_valid.tolist(), strict=True
        ):
            if valid:
                msg = PoseStamped(header=header)
                msg.pose.position.x, msg.pose.position.y = x, y
                o = msg.pose.orientation
                o.x, o.y, o.z, o.w = yaw_quaternion(yaw)
                pub.publish(msg)

    def on_diagnostics(self) -> None:
        status = {**self.input.status(), 'unhandled samples': str(self.unhandled)}
        report = self.health.report(self.tracker.stats, status, self.input.counters())
        status = DiagnosticStatus(
            level=bytes([report.level]),
            name=f'{self.get_fully_qualified_name()}: mocap tracking',
            message=report.message,
            hardware_id=self.values['input'],
            values=[KeyValue(key=key, value=value) for key, value in report.values],
        )
        self.diagnostics_pub.publish(
            DiagnosticArray(header=Header(stamp=self.get_clock().now().to_msg()), status=[status])
        )

    def shutdown(self) -> None:
        self.input.stop()
        print(
            f'mocap_bridge: published {self.published} messages on {self.state_pub.topic_name}',
            flush=True,
        )


def state_message(state: TrackedState, header: Header, joint_names: list[str]) -> SwimmerState:
    """The SwimmerState message of a tracked state."""
    x, y, beta = state.body_pose.tolist()
    u, w, omega = state.body_velocity.tolist()
    body_velocity = Twist()
    body_velocity.linear.x, body_velocity.linear.y, body_velocity.angular.z = u, w, omega
    return SwimmerState(
        header=header,
        frame_number=state.frame_number,
        valid=state.valid,
        body_pose=Pose2D(x=x, y=y, theta=beta),
        body_velocity=body_velocity,
        joint_names=joint_names,
        joint_angles=state.joint_angles.tolist(),
        joint_rates=state.joint_rates.tolist(),
        links=_link_poses(state, state.links),
        links_raw=_link_poses(state, state.links_raw),
        latency=state.latency,
    )


def _link_poses(state: TrackedState, poses: np.ndarray) -> list[LinkPose]:
    return [
        LinkPose(x=x, y=y, yaw=yaw, valid=valid, tracked=tracked, mean_error=error)
        for (x, y, yaw), valid, tracked, error in zip(
            poses.tolist(),
            state.link_valid.tolist(),
            state.link_tracked.tolist(),
            state.mean_errors.tolist(),
            strict=True,
        )
    ]


def main() -> None:
    logging.basicConfig(level=logging.INFO, format='[%(levelname)s] [%(name)s]: %(message)s')
    exit_now(run(MocapBridge, 'mocap_bridge', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
