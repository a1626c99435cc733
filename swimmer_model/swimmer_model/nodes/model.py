"""model node: the perfect-fluid prediction alongside the measured swimmer.

Subscribes <ns>/state (measured) and <ns>/joint_setpoints (gait cycle boundaries);
publishes <ns>/prediction (ModelPrediction) for every mocap state, <ns>/cycles
(CycleSummary, with the cycle's gait, quality and whether it is usable, as the run report
decides) per gait cycle, and <ns>/outlines (MarkerArray) of the measured and the
predicted swimmer. Times are the messages' header stamps, so a replayed session gives the
same predictions as the live one. The prediction and the stop: analysis.live_prediction.
"""

import time
from collections import deque

import numpy as np
from rclpy.duration import Duration
from rclpy.node import Node
from swimmer_msgs.msg import CycleSummary, JointSetpoints, ModelPrediction, SwimmerState
from visualization_msgs.msg import MarkerArray

from swimmer_model.analysis import live_prediction as live
from swimmer_model.analysis.outlines import outlines
from swimmer_model.config.parameters import ModelParams
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.nodes.model_messages import cycle_msg, outline_markers, prediction_msg
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import BACKLOG_QOS, DATA_QOS
from swimmer_model.ros.raw_take import drain
from swimmer_model.ros.stamps import stamp_seconds

PARAMS = param_specs(ModelParams)
EXPIRE_PERIOD = 0.1  # [s] between checks for states that wait for setpoints that never come
DELIVERY_TIMEOUT = 0.1  # [s] longest wait for the readers to acknowledge the last results
BUSY_WINDOW = 100_000  # processing times kept for the shutdown report


class ModelNode(Node):
    """Feeds live.LivePrediction from the topics and publishes what it returns."""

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
        self.core = live.LivePrediction(self.swimmer)
        self.published = 0
        self.busy: deque[float] = deque(maxlen=BUSY_WINDOW)  # processing times [s]
        self.pred_pub = self.create_publisher(ModelPrediction, names.PREDICTION, DATA_QOS)
        self.cycle_pub = self.create_publisher(CycleSummary, names.CYCLES, DATA_QOS)
        self.outline_pub = self.create_publisher(MarkerArray, names.OUTLINES, 10)
        self.inputs = [
            (self.create_subscription(t, topic, call, BACKLOG_QOS), call)
            for t, topic, call in (
                (SwimmerState, names.STATE, self.on_state),
                (JointSetpoints, names.JOINT_SETPOINTS, self.on_setpoints),
            )
        ]
        self.setpoints = self.inputs[1][0]
        self.latest: tuple[live.Prediction, np.ndarray] | None = None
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
        refusal = self.core.refusal(len(msg.joint_angles), len(msg.joint_rates))
        if refusal is not None:
            self.get_logger().warning(refusal, throttle_duration_sec=5.0)
            return
        pose = np.array([msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta])
        theta, rates = np.asarray(msg.joint_angles), np.asarray(msg.joint_rates)
        t = stamp_seconds(msg.header.stamp)
        sample = live.measured_state(t, pose, theta, rates, msg.valid, key=(msg.header, theta))
        self.publish(self.core.add_state(sample))
        self.busy.append(time.perf_counter() - started)

    def publish(self, results: list[live.Result]) -> None:
        """Publish the predictions (with their state's header) and closed cycles."""
        for prediction, finished in results:
            if prediction is not None:
                header, theta = prediction.key
                self.pred_pub.publish(prediction_msg(header, prediction, self.delta))
                self.published += 1
                self.latest = (prediction, theta)
            if finished is not None:
                self.cycle_pub.publish(cycle_msg(finished, self.delta))

    def on_outline_timer(self) -> None:
        if self.latest is None:
            return
        prediction, theta = self.latest
        ellipses = outlines(self.swimmer, prediction, theta)
        self.outline_pub.publish(outline_markers(ellipses, self.frame_id, prediction.t))

    def shutdown(self) -> None:
        """The stop's results (live_prediction.stop: DDS drained, the setpoints the last
        states need waited for while their publisher is up), sent while the context is still
        up and acknowledged, then the report."""

        def sources_up() -> bool:
            return bool(self.count_publishers(self.setpoints.topic_name))

        self.publish(
            live.stop(self.core, lambda: drain(self.inputs), sources_up, time.monotonic, time.sleep)
        )
        for publisher in (self.pred_pub, self.cycle_pub):  # sent from a background thread
            publisher.wait_for_all_acked(Duration(seconds=DELIVERY_TIMEOUT))
        if self.busy:
            print(f'model: {live.processing_summary(self.busy)}', flush=True)
        print(
            f'model: published {self.published} messages on {self.pred_pub.topic_name}', flush=True
        )


def main() -> None:
    exit_now(run(ModelNode, 'model', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
