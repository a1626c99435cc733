"""The model node's messages from its core's values: predictions, cycle summaries, outlines."""

import math

import numpy as np
from geometry_msgs.msg import Pose2D
from std_msgs.msg import Header
from swimmer_msgs.msg import CycleSummary, Gait, ModelPrediction
from visualization_msgs.msg import Marker, MarkerArray

from swimmer_model.analysis.live_prediction import CycleResult, Prediction
from swimmer_model.analysis.outlines import Ellipse
from swimmer_model.ros.stamps import seconds_stamp

OUTLINE_THICKNESS = 0.01  # [m] drawn height of a link ellipse


def pose2d(values: np.ndarray) -> Pose2D:
    return Pose2D(x=float(values[0]), y=float(values[1]), theta=float(values[2]))


def prediction_msg(header: Header, p: Prediction, delta: float) -> ModelPrediction:
    msg = ModelPrediction(
        cycle=max(p.cycle, 0),  # uint32: 0 before the first setpoint
        delta=delta,
        valid=p.valid,
        measured=pose2d(p.measured),
        predicted=pose2d(p.predicted),
        error=pose2d(p.error),
        predicted_open_loop=pose2d(p.open_loop),
        predicted_valid=p.predicted_valid,
    )
    if np.isfinite(p.open_loop_anchor):
        msg.open_loop_anchor = seconds_stamp(p.open_loop_anchor)
    msg.header = header
    return msg


def cycle_msg(result: CycleResult, delta: float) -> CycleSummary:
    c, q = result.cycle, result.cycle.quality
    msg = CycleSummary(
        cycle=c.index,
        gait_id=c.gait_id,
        delta=delta,
        start=seconds_stamp(c.start),
        end=seconds_stamp(c.end),
        samples=q.received,
        invalid_samples=q.invalid,
        expected_samples=q.expected,
        lost_samples=q.lost,
        longest_gap=float(q.longest_gap),
        usable=c.usable,
        excluded=q.excluded,
        prediction_valid=c.path is not None,
    )
    if isinstance(result.info.gait, Gait):
        msg.gait = result.info.gait
    msg.measured_dx, msg.measured_dy, msg.measured_dyaw = map(float, c.measured)
    msg.predicted_dx, msg.predicted_dy, msg.predicted_dyaw = map(float, result.predicted)
    return msg


def outline_markers(ellipses: list[Ellipse], frame_id: str, t: float) -> MarkerArray:
    """One CYLINDER marker per link ellipse, stamped t [s]."""
    markers = MarkerArray()
    for e in ellipses:
        marker = Marker(ns=e.ns, id=e.index, type=Marker.CYLINDER, action=Marker.ADD)
        marker.header.frame_id = frame_id
        marker.header.stamp = seconds_stamp(t)
        marker.pose.position.x, marker.pose.position.y = e.x, e.y
        marker.pose.orientation.z = math.sin(e.yaw / 2)
        marker.pose.orientation.w = math.cos(e.yaw / 2)
        marker.scale.x, marker.scale.y, marker.scale.z = 2 * e.a, 2 * e.b, OUTLINE_THICKNESS
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = e.rgba
        markers.markers.append(marker)
    return markers
