"""model node: the perfect-fluid prediction alongside the measured swimmer.

Subscribes /swimmer/state (measured) and /swimmer/joint_setpoints (gait cycle boundaries);
publishes /swimmer/prediction (ModelPrediction) per mocap sample, /swimmer/cycles
(CycleSummary) per gait cycle, and /swimmer/outlines (MarkerArray) of the measured and the
predicted swimmer. Times are the messages' header stamps, so a replayed session gives the
same predictions as the live one.
"""

import sys
import time
from collections import deque

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Pose2D
from rclpy.node import Node
from std_msgs.msg import Header
from swimmer_msgs.msg import CycleSummary, JointSetpoints, ModelPrediction, SwimmerState
from visualization_msgs.msg import Marker, MarkerArray

from swimmer_model.analysis.live_prediction import (
    CycleResult,
    LivePrediction,
    Prediction,
    Result,
    Sample,
)
from swimmer_model.config.parameters import ModelParams
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.physics import se2
from swimmer_model.physics.kinematics import link_poses
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import DATA_QOS, HISTORY_QOS

PARAMS = param_specs(ModelParams)
BUSY_WINDOW = 100_000  # processing times kept for the shutdown report
OUTLINE_THICKNESS = 0.01  # [m] drawn height of a link ellipse
MEASURED_RGBA = (0.1, 0.7, 0.2, 0.8)
PREDICTED_RGBA = (1.0, 0.5, 0.0, 0.6)


def stamp_seconds(stamp: Time) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def seconds_stamp(t: float) -> Time:
    sec = int(np.floor(t))
    return Time(sec=sec, nanosec=min(int(round((t - sec) * 1e9)), 999_999_999))


def pose2d(values: np.ndarray) -> Pose2D:
    return Pose2D(x=float(values[0]), y=float(values[1]), theta=float(values[2]))


class ModelNode(Node):
    """Feeds LivePrediction from the topics and publishes what it returns."""

    def __init__(self) -> None:
        super().__init__('model')
        values = declare(self, PARAMS)
        try:
            robot = load_robot(values['robot_config'])
        except ConfigError as error:
            raise NodeStartError(error) from None
        self.swimmer = robot.swimmer.with_delta(values['delta'])
        self.delta = values['delta']
        self.frame_id = values['frame_id']
        self.core = LivePrediction(self.swimmer)
        self.published = 0
        self.busy: deque[float] = deque(maxlen=BUSY_WINDOW)  # processing times [s]
        self.pred_pub = self.create_publisher(ModelPrediction, '/swimmer/prediction', DATA_QOS)
        self.cycle_pub = self.create_publisher(CycleSummary, '/swimmer/cycles', DATA_QOS)
        self.outline_pub = self.create_publisher(MarkerArray, '/swimmer/outlines', 10)
        # The whole history: a prediction integrates from the first state on.
        self.create_subscription(SwimmerState, '/swimmer/state', self.on_state, HISTORY_QOS)
        self.create_subscription(
            JointSetpoints, '/swimmer/joint_setpoints', self.on_setpoints, HISTORY_QOS
        )
        self.latest: tuple[Prediction, np.ndarray] | None = None
        if values['outline_rate'] > 0:
            self.create_timer(1.0 / values['outline_rate'], self.on_outline_timer)

    def on_setpoints(self, msg: JointSetpoints) -> None:
        self.publish(
            self.core.add_setpoint(
                stamp_seconds(msg.header.stamp), msg.phase, msg.cycle, msg.gait_id
            )
        )

    def on_state(self, msg: SwimmerState) -> None:
        started = time.perf_counter()
        n = self.swimmer.n_joints
        if len(msg.joint_angles) != n or len(msg.joint_rates) != n:
            self.get_logger().warning(
                f'state with {len(msg.joint_angles)} joint angles, the robot has {n}: ignored',
                throttle_duration_sec=5.0,
            )
            return
        pose = np.array([msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta])
        theta = np.asarray(msg.joint_angles)
        valid = bool(msg.valid) and bool(
            np.all(np.isfinite(pose))
            and np.all(np.isfinite(theta))
            and np.all(np.isfinite(msg.joint_rates))
        )
        sample = Sample(
            stamp_seconds(msg.header.stamp),
            pose,
            theta,
            np.asarray(msg.joint_rates),
            valid,
            key=(msg.header, theta),
        )
        self.publish(self.core.add_state(sample))
        self.busy.append(time.perf_counter() - started)

    def publish(self, results: list[Result]) -> None:
        """Publish the predictions (with their state's header) and closed cycles."""
        for prediction, finished in results:
            if prediction is not None:
                header, theta = prediction.key
                self.pred_pub.publish(self.prediction_msg(header, prediction))
                self.published += 1
                self.latest = (prediction, theta)
            if finished is not None:
                self.cycle_pub.publish(self.cycle_msg(finished))

    def prediction_msg(self, header: Header, p: Prediction) -> ModelPrediction:
        msg = ModelPrediction(
            cycle=p.cycle,
            delta=self.delta,
            valid=p.valid,
            measured=pose2d(p.measured),
            predicted=pose2d(p.predicted),
            error=pose2d(p.error),
            predicted_open_loop=pose2d(p.open_loop),
        )
        msg.header = header
        return msg

    def cycle_msg(self, c: CycleResult) -> CycleSummary:
        msg = CycleSummary(
            cycle=c.cycle,
            gait_id=c.gait_id,
            delta=self.delta,
            start=seconds_stamp(c.start),
            end=seconds_stamp(c.end),
            samples=c.samples,
            invalid_samples=c.invalid_samples,
        )
        msg.measured_dx, msg.measured_dy, msg.measured_dyaw = map(float, c.measured)
        msg.predicted_dx, msg.predicted_dy, msg.predicted_dyaw = map(float, c.predicted)
        return msg

    def on_outline_timer(self) -> None:
        if self.latest is None:
            return
        prediction, theta = self.latest
        local = link_poses(self.swimmer, theta)  # (N, 3) in the base link's frame
        markers = MarkerArray()
        for ns, base, rgba in (
            ('measured', prediction.measured, MEASURED_RGBA),
            ('predicted', prediction.predicted, PREDICTED_RGBA),
        ):
            for k, link_pose in enumerate(se2.compose(base, local)):
                markers.markers.append(self.ellipse(ns, k, link_pose, rgba))
        self.outline_pub.publish(markers)

    def ellipse(self, ns: str, k: int, pose: np.ndarray, rgba: tuple) -> Marker:
        link = self.swimmer.links[k]
        marker = Marker(ns=ns, id=k, type=Marker.CYLINDER, action=Marker.ADD)
        marker.header.frame_id = self.frame_id
        marker.header.stamp = seconds_stamp(self.latest[0].t)
        marker.pose.position.x, marker.pose.position.y = float(pose[0]), float(pose[1])
        marker.pose.orientation.z = float(np.sin(pose[2] / 2))
        marker.pose.orientation.w = float(np.cos(pose[2] / 2))
        marker.scale.x, marker.scale.y, marker.scale.z = 2 * link.a, 2 * link.b, OUTLINE_THICKNESS
        marker.color.r, marker.color.g, marker.color.b, marker.color.a = rgba
        return marker

    def shutdown(self) -> None:
        if self.busy:
            busy = np.array(self.busy) * 1e3
            print(
                f'model: {len(busy)} states, processing p50 {np.percentile(busy, 50):.3f} ms, '
                f'p99 {np.percentile(busy, 99):.3f} ms',
                flush=True,
            )
        print(f'model: published {self.published} messages on /swimmer/prediction', flush=True)


def main() -> None:
    sys.exit(run(ModelNode, 'model', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
