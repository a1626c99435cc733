"""frames node: the swimmer's TF tree, odometry, path and pool walls, for RViz and Foxglove.

Subscribes `state` (SwimmerState) and `prediction` (ModelPrediction) under its namespace.
Publishes /tf_static once (pool -> mocap), /tf at the mocap rate (pool -> NS/body -> NS/<link>
from each state, pool -> NS/predicted/body -> NS/predicted/<link> from each prediction),
nav_msgs/Odometry on `odometry` and `predicted/odometry`, nav_msgs/Path on `path` (measured)
and `predicted/path` (the open-loop prediction from the trial's start), and the pool's walls
as a latched MarkerArray on `pool_walls`. Frames and their meaning: swimmer_bringup.view.frames.
"""

import sys

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from nav_msgs.msg import Odometry, Path
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from std_msgs.msg import Header
from swimmer_msgs.msg import ModelPrediction, SwimmerState
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker, MarkerArray

from swimmer_bringup.view.frames import (
    POOL_FRAME,
    Frame,
    PathHistory,
    StampJoin,
    SwimmerFrames,
    TwistEstimator,
    wall_outline,
)
from swimmer_driver.mocap.mapping import load_mocap
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import ParamSpec, declare
from swimmer_model.ros.qos import BACKLOG_QOS, DATA_QOS
from swimmer_model.ros.raw_take import drain
from swimmer_model.ros.stamps import seconds_stamp, stamp_seconds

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
# States (and predictions) waiting for their other half: the model holds its first
# predictions until the gait's first setpoint, then sends them at once (60 s at 100 Hz).
JOIN_MEMORY = 6000
WALL_WIDTH = 0.02  # [m] drawn width of the wall lines
WALL_RGBA = (0.2, 0.4, 0.9, 1.0)


def transform(frame: Frame, stamp: Time) -> TransformStamped:
    msg = TransformStamped(child_frame_id=frame.child)
    msg.header.stamp, msg.header.frame_id = stamp, frame.parent
    msg.transform.translation.x, msg.transform.translation.y = frame.x, frame.y
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = frame.rotation()
    return msg


def odometry(header: Header, child: str, pose, twist) -> Odometry:
    """Pose (x, y, yaw) in the pool frame, twist (vx, vy, wz) in the child (body) frame."""
    msg = Odometry(header=Header(stamp=header.stamp, frame_id=POOL_FRAME), child_frame_id=child)
    p = msg.pose.pose
    p.position.x, p.position.y = float(pose[0]), float(pose[1])
    _, _, p.orientation.z, p.orientation.w = Frame('', '', 0.0, 0.0, float(pose[2])).rotation()
    v = msg.twist.twist
    v.linear.x, v.linear.y, v.angular.z = map(float, twist)
    return msg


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
        self.frames = SwimmerFrames(robot.swimmer, self.get_namespace())
        self.join = StampJoin(JOIN_MEMORY)
        self.predicted_twist = TwistEstimator()
        self.paths = {
            key: PathHistory(values['path_sample'], values['path_length'])
            for key in ('measured', 'predicted')
        }
        self.tf_pub = self.create_publisher(TFMessage, '/tf', DATA_QOS)
        self.odometry_pub = self.create_publisher(Odometry, 'odometry', DATA_QOS)
        self.predicted_odometry_pub = self.create_publisher(
            Odometry, 'predicted/odometry', DATA_QOS
        )
        self.path_pubs = {
            'measured': self.create_publisher(Path, 'path', DATA_QOS),
            'predicted': self.create_publisher(Path, 'predicted/path', DATA_QOS),
        }
        now = self.get_clock().now().to_msg()
        static = self.create_publisher(TFMessage, '/tf_static', LATCHED)
        static.publish(
            TFMessage(transforms=[transform(f, now) for f in self.frames.static(mocap.up_axis)])
        )
        if mocap.pool is not None:
            walls = self.create_publisher(MarkerArray, 'pool_walls', LATCHED)
            walls.publish(MarkerArray(markers=[self.wall_marker(mocap.pool, now)]))
        self.counts = {'states': 0, 'predictions': 0, 'repeated stamps': 0}
        self.latest = {'measured': (-1, 0), 'predicted': (-1, 0)}
        self.inputs = [
            (
                self.create_subscription(SwimmerState, 'state', self.on_state, BACKLOG_QOS),
                self.on_state,
            ),
            (
                self.create_subscription(
                    ModelPrediction, 'prediction', self.on_prediction, BACKLOG_QOS
                ),
                self.on_prediction,
            ),
        ]
        self.create_timer(values['path_period'], self.publish_paths)

    def on_state(self, msg: SwimmerState) -> None:
        if len(msg.links) != len(self.frames.links):
            self.get_logger().warning(
                f'state with {len(msg.links)} links, the robot has {len(self.frames.links)}: '
                'ignored',
                throttle_duration_sec=5.0,
            )
            return
        stamp = msg.header.stamp
        waiting = self.join.add_state((stamp.sec, stamp.nanosec), list(msg.joint_angles))
        if waiting is not None:
            self.on_prediction(waiting)
        if not msg.valid and not any(link.valid for link in msg.links):
            return
        body = (msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta)
        if self.newer('measured', stamp):
            links = [(link.x, link.y, link.yaw) for link in msg.links]
            valid = [link.valid for link in msg.links]
            frames = self.frames.measured(body, links, valid)
            self.tf_pub.publish(TFMessage(transforms=[transform(f, stamp) for f in frames]))
        v = msg.body_velocity
        self.odometry_pub.publish(
            odometry(msg.header, self.frames.body, body, (v.linear.x, v.linear.y, v.angular.z))
        )
        self.paths['measured'].add(stamp_seconds(stamp), body)
        self.counts['states'] += 1

    def on_prediction(self, msg: ModelPrediction) -> None:
        stamp = msg.header.stamp
        theta = self.join.add_prediction((stamp.sec, stamp.nanosec), msg)
        if theta is None or len(theta) != self.frames.swimmer.n_joints:
            return  # its state is not here yet (it waits), or has the wrong shape
        body = (msg.predicted.x, msg.predicted.y, msg.predicted.theta)
        if self.newer('predicted', stamp):
            frames = self.frames.predicted(body, theta)
            self.tf_pub.publish(TFMessage(transforms=[transform(f, stamp) for f in frames]))
        open_loop = (
            msg.predicted_open_loop.x,
            msg.predicted_open_loop.y,
            msg.predicted_open_loop.theta,
        )
        twist = self.predicted_twist.update(stamp_seconds(stamp), open_loop)
        self.predicted_odometry_pub.publish(
            odometry(msg.header, self.frames.predicted_body, body, twist)
        )
        self.paths['predicted'].add(stamp_seconds(stamp), open_loop)
        self.counts['predictions'] += 1

    def newer(self, tree: str, stamp: Time) -> bool:
        """Whether stamp is after the last one of this tree's transforms: tf2 refuses a
        transform repeated at one stamp (TF_REPEATED_DATA), so a repeat is counted instead."""
        t = (stamp.sec, stamp.nanosec)
        if t <= self.latest[tree]:
            self.counts['repeated stamps'] += 1
            return False
        self.latest[tree] = t
        return True

    def publish_paths(self) -> None:
        for key, history in self.paths.items():
            if not history.poses:
                continue
            msg = Path()
            msg.header.frame_id = POOL_FRAME
            msg.header.stamp = seconds_stamp(history.poses[-1][0])
            for t, x, y, yaw in history.poses:
                pose = PoseStamped()
                pose.header.frame_id, pose.header.stamp = POOL_FRAME, seconds_stamp(t)
                pose.pose.position.x, pose.pose.position.y = x, y
                _, _, pose.pose.orientation.z, pose.pose.orientation.w = Frame(
                    '', '', 0.0, 0.0, yaw
                ).rotation()
                msg.poses.append(pose)
            self.path_pubs[key].publish(msg)

    def wall_marker(self, pool, stamp: Time) -> Marker:
        marker = Marker(ns='pool', id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
        marker.header.frame_id, marker.header.stamp = POOL_FRAME, stamp
        marker.pose.orientation.w = 1.0
        marker.scale.x = WALL_WIDTH
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = WALL_RGBA
        marker.points = [Point(x=x, y=y) for x, y in wall_outline(pool.length, pool.width)]
        return marker

    def shutdown(self) -> None:
        """Handle what DDS still holds (a node behind on a loaded machine), then report."""
        drain(self.inputs)
        print(
            f'frames: {self.counts["states"]} states and {self.counts["predictions"]} '
            f'predictions, {self.counts["repeated stamps"]} with a repeated stamp (no /tf)',
            flush=True,
        )


def main() -> None:
    sys.exit(run(FramesNode, 'frames', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
