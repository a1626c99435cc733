"""frames node: the swimmer's TF tree, odometry, path and pool walls, for RViz and Foxglove.

Subscribes `state` (SwimmerState) and `prediction` (ModelPrediction) under its namespace.
Publishes /tf_static once (pool -> mocap), /tf at the mocap rate (pool -> NS/body -> NS/<link>
from each state, pool -> NS/predicted/body -> NS/predicted/<link> from each prediction),
nav_msgs/Odometry on `odometry` and `predicted/odometry`, nav_msgs/Path on `path` (measured)
and `predicted/path` (the open-loop prediction from the trial's start), and the pool's walls
as a latched MarkerArray on `pool_walls`. Frames and their meaning: swimmer_bringup.view.tf_tree;
what is published for each message: view.live_frames.
"""

import sys

from builtin_interfaces.msg import Time
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from swimmer_msgs.msg import ModelPrediction, SwimmerState
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import MarkerArray

from swimmer_bringup.nodes.view_messages import odometry, path, tf_message, wall_marker
from swimmer_bringup.view.live_frames import LiveFrames, MeasuredState, PredictedState, ViewUpdate
from swimmer_driver.mocap.mapping import load_mocap
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import ParamSpec, declare
from swimmer_model.ros.qos import BACKLOG_QOS, DATA_QOS
from swimmer_model.ros.raw_take import drain
from swimmer_model.ros.stamps import stamp_seconds

PARAMS = (
    ParamSpec('robot_config', '', 'robot YAML (links, geometry)', read_only=True),
    ParamSpec('mocap_config', '', 'mocap YAML (up axis, pool walls)', read_only=True),
    ParamSpec('path_sample', 0.1, 'path: s between kept poses', 0.001, 60.0, read_only=True),
    ParamSpec('path_length', 600, 'path: poses kept (the newest)', 2, 100000, read_only=True),
    ParamSpec('path_period', 1.0, 'path: s between published paths', 0.01, 60.0, read_only=True),
)
LATCHED = QoSProfile(
    depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL
)


class FramesNode(Node):
    """Turns each state and prediction into transforms and odometry, as they arrive."""

    def __init__(self) -> None:
        super().__init__('frames')
        values = declare(self, PARAMS)
        try:
            robot = load_robot(values['robot_config'])
            mocap = load_mocap(values['mocap_config'], robot.swimmer.n_links)
        except ConfigError as error:
            raise NodeStartError(error) from None
        self.core = LiveFrames(
            robot.swimmer, self.get_namespace(), values['path_sample'], values['path_length']
        )
        self.tf_pub = self.create_publisher(TFMessage, '/tf', DATA_QOS)
        self.odometry_pubs = {
            'measured': self.create_publisher(Odometry, 'odometry', DATA_QOS),
            'predicted': self.create_publisher(Odometry, 'predicted/odometry', DATA_QOS),
        }
        self.path_pubs = {
            'measured': self.create_publisher(Path, 'path', DATA_QOS),
            'predicted': self.create_publisher(Path, 'predicted/path', DATA_QOS),
        }
        now = self.get_clock().now().to_msg()
        static = self.create_publisher(TFMessage, '/tf_static', LATCHED)
        frames = self.core.frames.static(mocap.up_axis)
        static.publish(tf_message(frames, now))
        if mocap.pool is not None:
            walls = self.create_publisher(MarkerArray, 'pool_walls', LATCHED)
            walls.publish(
                MarkerArray(markers=[wall_marker(mocap.pool.length, mocap.pool.width, now)])
            )
        self.inputs = [
            (self.create_subscription(t, topic, call, BACKLOG_QOS), call)
            for t, topic, call in (
                (SwimmerState, 'state', self.on_state),
                (ModelPrediction, 'prediction', self.on_prediction),
            )
        ]
        self.create_timer(values['path_period'], self.publish_paths)

    def on_state(self, msg: SwimmerState) -> None:
        refusal = self.core.refusal(len(msg.links))
        if refusal is not None:
            self.get_logger().warning(refusal, throttle_duration_sec=5.0)
            return
        stamp, b, v = msg.header.stamp, msg.body_pose, msg.body_velocity
        state = MeasuredState(
            (stamp.sec, stamp.nanosec),
            stamp_seconds(stamp),
            msg.valid,
            (b.x, b.y, b.theta),
            (v.linear.x, v.linear.y, v.angular.z),
            [(link.x, link.y, link.yaw) for link in msg.links],
            [link.valid for link in msg.links],
            list(msg.joint_angles),
        )
        self.publish(self.core.add_state(state))

    def on_prediction(self, msg: ModelPrediction) -> None:
        stamp, p, o = msg.header.stamp, msg.predicted, msg.predicted_open_loop
        prediction = PredictedState(
            (stamp.sec, stamp.nanosec),
            stamp_seconds(stamp),
            (p.x, p.y, p.theta),
            (o.x, o.y, o.theta),
        )
        self.publish(self.core.add_prediction(prediction))

    def publish(self, updates: list[ViewUpdate]) -> None:
        for update in updates:
            stamp = Time(sec=update.stamp[0], nanosec=update.stamp[1])
            if update.transforms:
                self.tf_pub.publish(tf_message(update.transforms, stamp))
            self.odometry_pubs[update.tree].publish(odometry(update, stamp))

    def publish_paths(self) -> None:
        for tree, history in self.core.paths.items():
            if history.poses:
                self.path_pubs[tree].publish(path(history.poses))

    def shutdown(self) -> None:
        """Handle what DDS still holds (a node behind on a loaded machine), then report."""
        drain(self.inputs)
        print(f'frames: {self.core.summary()}', flush=True)


def main() -> None:
    sys.exit(run(FramesNode, 'frames', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
