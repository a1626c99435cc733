"""The mocap bridge's messages from its core's values (mocap.bridge): SwimmerState,
JointState, the links' PoseStamped and the diagnostics status."""

from diagnostic_msgs.msg import DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose2D, PoseStamped, Twist
from sensor_msgs.msg import JointState
from std_msgs.msg import Header
from swimmer_msgs.msg import LinkPose, SwimmerState

from swimmer_driver.mocap.bridge import JointReading, LinkPoseOut, link_readings
from swimmer_driver.mocap.diagnostics import HealthReport
from swimmer_driver.mocap.tracker import TrackedState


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
        links=[LinkPose(**vars(r)) for r in link_readings(state, state.links)],
        links_raw=[LinkPose(**vars(r)) for r in link_readings(state, state.links_raw)],
        latency=state.latency,
    )


def joint_state(reading: JointReading, header: Header) -> JointState:
    return JointState(
        header=header,
        name=reading.names,
        position=reading.positions,
        velocity=reading.velocities,
    )


def pose_stamped(link: LinkPoseOut, header: Header) -> PoseStamped:
    msg = PoseStamped(header=header)
    msg.pose.position.x, msg.pose.position.y = link.x, link.y
    o = msg.pose.orientation
    o.x, o.y, o.z, o.w = link.quaternion
    return msg


def diagnostic_status(report: HealthReport, name: str, hardware_id: str) -> DiagnosticStatus:
    return DiagnosticStatus(
        level=bytes([report.level]),
        name=name,
        message=report.message,
        hardware_id=hardware_id,
        values=[KeyValue(key=key, value=value) for key, value in report.values],
    )
