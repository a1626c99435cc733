"""model node: the perfect-fluid prediction alongside the measured swimmer.

Subscribes <ns>/state (measured) and <ns>/joint_setpoints (gait cycle boundaries);
publishes <ns>/prediction (ModelPrediction) for every mocap state, <ns>/cycles
(CycleSummary, with the cycle's gait, quality and whether it is usable, as the run report
decides) per gait cycle, and <ns>/outlines (MarkerArray) of the measured and the
predicted swimmer. Times are the messages' header stamps, so a replayed session gives the
same predictions as the live one.
"""

import time
from collections import deque

import numpy as np
from geometry_msgs.msg import Pose2D
from rclpy.duration import Duration
from rclpy.node import Node
from std_msgs.msg import Header
from swimmer_msgs.msg import CycleSummary, Gait, JointSetpoints, ModelPrediction, SwimmerState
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
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import BACKLOG_QOS, DATA_QOS
from swimmer_model.ros.raw_take import drain
from swimmer_model.ros.stamps import seconds_stamp, stamp_seconds

PARAMS = param_specs(ModelParams)
EXPIRE_PERIOD = 0.1  # [s] between checks for states that wait for setpoints that never come
SOURCE_WAIT = 1.0  # [s] at the stop, the longest wait for the setpoints the last states need
SOURCE_POLL = 0.01  # [s] between looks at what has come meanwhile
DELIVERY_TIMEOUT = 0.1  # [s] longest wait for the readers to acknowledge the last results
BUSY_WINDOW = 100_000  # processing times kept for the shutdown report
OUTLINE_THICKNESS = 0.01  # [m] drawn height of a link ellipse
MEASURED_RGBA = (0.1, 0.7, 0.2, 0.8)
PREDICTED_RGBA = (1.0, 0.5, 0.0, 0.6)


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
        self.pred_pub = self.create_publisher(ModelPrediction, names.PREDICTION, DATA_QOS)
        self.cycle_pub = self.create_publisher(CycleSummary, names.CYCLES, DATA_QOS)
        self.outline_pub = self.create_publisher(MarkerArray, names.OUTLINES, 10)
        self.setpoints = self.create_subscription(
            JointSetpoints, names.JOINT_SETPOINTS, self.on_setpoints, BACKLOG_QOS
        )
        self.inputs = [
            (
                self.create_subscription(SwimmerState, names.STATE, self.on_state, BACKLOG_QOS),
                self.on_state,
            ),
            (self.setpoints, self.on_setpoints),
        ]
        self.latest: tuple[Prediction, np.ndarray] | None = None
        self.create_timer(EXPIRE_PERIOD, self.on_expire_timer)
        if values['outline_rate'] > 0:
            self.create_timer(1.0 / values['outline_rate'], self.on_outline_timer)

    def on_setpoints(self, msg: JointSetpoints) -> None:
        self.publish(
            self.core.add_setpoint(
                stamp_seconds(msg.header.stamp),
                msg.phase,
                msg.cycle,
                msg.gait_id,
                msg.state,
                msg.gait,
                msg.gait.frequency,
            )
        )

    def on_expire_timer(self) -> None:
        """States left waiting (the setpoints stopped first) still get their predictions."""
        self.publish(self.core.expire(stamp_seconds(self.get_clock().now().to_msg())))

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
            cycle=max(p.cycle, 0),  # uint32: 0 before the first setpoint
            delta=self.delta,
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

    def cycle_msg(self, result: CycleResult) -> CycleSummary:
        c, q = result.cycle, result.cycle.quality
        msg = CycleSummary(
            cycle=c.index,
            gait_id=c.gait_id,
            delta=self.delta,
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

    def on_outline_timer(self) -> None:
        if self.latest is None:
            return
        prediction, theta = self.latest
        local = link_poses(self.swimmer, theta)  # (N, 3) in the base link's frame
        markers = MarkerArray()
        shown = [('measured', prediction.measured, MEASURED_RGBA)]
        if prediction.predicted_valid:
            shown.append(('predicted', prediction.predicted, PREDICTED_RGBA))
        for ns, base, rgba in shown:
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
        """Handle what DDS still holds; then, while the states known at the stop wait for their
        setpoints and a setpoint publisher is up (a session stops the gait generator with this
        node: it sends a few more), what comes for up to SOURCE_WAIT; then the rest. Flushed
        at once, those states would take the last known cycle where a replay of the recording,
        with the gait's last setpoints, gives the next."""
        drain(self.inputs)
        stopped = self.core.waiting
        deadline = time.monotonic() + SOURCE_WAIT
        while stopped is not None:
            waiting = self.core.waiting
            done = (
                waiting is None
                or waiting[0] > stopped[1]
                or not self.count_publishers(self.setpoints.topic_name)
                or time.monotonic() > deadline
            )
            drain(self.inputs)  # after the look: what came before the publisher left
            if done:
                break
            time.sleep(SOURCE_POLL)
        self.publish(self.core.flush())  # the context is still up: the last states' results
        for publisher in (self.pred_pub, self.cycle_pub):  # sent from a background thread
            publisher.wait_for_all_acked(Duration(seconds=DELIVERY_TIMEOUT))
        if self.busy:
            busy = np.array(self.busy) * 1e3
            print(
                f'model: {len(busy)} states, processing p50 {np.percentile(busy, 50):.3f} ms, '
                f'p99 {np.percentile(busy, 99):.3f} ms',
                flush=True,
            )
        print(
            f'model: published {self.published} messages on {self.pred_pub.topic_name}', flush=True
        )


def main() -> None:
    exit_now(run(ModelNode, 'model', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
