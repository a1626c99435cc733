"""The viewers' messages from the view cores' values: TF, odometry, path, the pool walls."""

from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, PoseStamped, TransformStamped
from nav_msgs.msg import Odometry, Path
from tf2_msgs.msg import TFMessage
from visualization_msgs.msg import Marker

from swimmer_bringup.view.live_frames import ViewUpdate
from swimmer_bringup.view.tf_tree import POOL_FRAME, Frame, wall_outline
from swimmer_model.ros.stamps import seconds_stamp

WALL_WIDTH = 0.02  # [m] drawn width of the wall lines
WALL_RGBA = (0.2, 0.4, 0.9, 1.0)


def transform(frame: Frame, stamp: Time) -> TransformStamped:
    msg = TransformStamped(child_frame_id=frame.child)
    msg.header.stamp, msg.header.frame_id = stamp, frame.parent
    msg.transform.translation.x, msg.transform.translation.y = frame.x, frame.y
    r = msg.transform.rotation
    r.x, r.y, r.z, r.w = frame.rotation()
    return msg


def tf_message(frames: list[Frame], stamp: Time) -> TFMessage:
    return TFMessage(transforms=[transform(f, stamp) for f in frames])


def yaw_z_w(yaw: float) -> tuple[float, float]:
    """The z and w of the quaternion of a turn by yaw about z."""
    return Frame('', '', 0.0, 0.0, yaw).rotation()[2:]


def odometry(update: ViewUpdate, stamp: Time) -> Odometry:
    """Pose (x, y, yaw) in the pool frame, twist (vx, vy, wz) in the child (body) frame."""
    msg = Odometry(child_frame_id=update.child)
    msg.header.stamp, msg.header.frame_id = stamp, POOL_FRAME
    p = msg.pose.pose
    p.position.x, p.position.y = float(update.pose[0]), float(update.pose[1])
    p.orientation.z, p.orientation.w = yaw_z_w(float(update.pose[2]))
    v = msg.twist.twist
    v.linear.x, v.linear.y, v.angular.z = map(float, update.twist)
    return msg


def path(poses) -> Path:
    """A path of (t, x, y, yaw) poses in the pool frame, stamped with its newest."""
    msg = Path()
    msg.header.frame_id = POOL_FRAME
    msg.header.stamp = seconds_stamp(poses[-1][0])
    for t, x, y, yaw in poses:
        pose = PoseStamped()
        pose.header.frame_id, pose.header.stamp = POOL_FRAME, seconds_stamp(t)
        pose.pose.position.x, pose.pose.position.y = x, y
        pose.pose.orientation.z, pose.pose.orientation.w = yaw_z_w(yaw)
        msg.poses.append(pose)
    return msg


def wall_marker(length: float, width: float, stamp: Time) -> Marker:
    """The pool's inner outline [m] as a line strip."""
    marker = Marker(ns='pool', id=0, type=Marker.LINE_STRIP, action=Marker.ADD)
    marker.header.frame_id, marker.header.stamp = POOL_FRAME, stamp
    marker.pose.orientation.w = 1.0
    marker.scale.x = WALL_WIDTH
    marker.color.r, marker.color.g, marker.color.b, marker.color.a = WALL_RGBA
    marker.points = [Point(x=x, y=y) for x, y in wall_outline(length, width)]
    return marker
