"""The steering core's status and health as swimmer_msgs/SteeringStatus and /diagnostics."""

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose2D
from swimmer_msgs.msg import SteeringStatus

from swimmer_model.control.steering_loop import Health, Level, Status
from swimmer_model.ros.stamps import ns_stamp

LEVELS = {
    Level.OK: DiagnosticStatus.OK,
    Level.WARN: DiagnosticStatus.WARN,
    Level.ERROR: DiagnosticStatus.ERROR,
}


def status_msg(status: Status) -> SteeringStatus:
    """A decision or hold; nan for the decision's values when there is none."""
    msg = SteeringStatus(
        gait_id=status.gait_id,
        cycle=status.cycle,
        target_cycle=status.cycle + 1,
        goal=status.goal,
        held=status.held,
        mode=status.mode,
    )
    msg.header.stamp = ns_stamp(status.stamp)
    if status.pose is not None:
        msg.pose = Pose2D(x=status.pose[0], y=status.pose[1], theta=status.pose[2])
    decision = status.decision
    if decision is not None:
        msg.target = [float(v) for v in decision.target]
        msg.heading_error = float(decision.heading_error)
        msg.bias = float(decision.bias)
        msg.stride_scale = float(decision.stride_scale)
        msg.clearance = float(decision.clearance)
    else:
        msg.heading_error = msg.bias = msg.clearance = msg.stride_scale = math.nan
    modulation = status.modulation
    if modulation is not None:
        msg.amplitude, msg.phase, msg.offset = (
            modulation.amplitude,
            modulation.phase,
            modulation.offset,
        )
        msg.stop = modulation.stop
    return msg


def diagnostics_msg(health: Health, name: str, hardware_id: str, stamp_ns: int) -> DiagnosticArray:
    """The health as one DiagnosticStatus of node `name`, its values as strings."""
    status = DiagnosticStatus(
        level=LEVELS[health.level],
        name=name,
        message=health.message,
        hardware_id=hardware_id,
        values=[KeyValue(key=k, value=str(v)) for k, v in health.values.items()],
    )
    array = DiagnosticArray(status=[status])
    array.header.stamp = ns_stamp(stamp_ns)
    return array
