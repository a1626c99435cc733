"""servo_driver node: joint setpoints in, MULTI frames to the RF module on a fixed period.

A thin shell over `servo.driver.Driver`: joint_setpoints (relative to the node's namespace)
in, each frame written out on servo_frames, the arm and bind services (allow_external_commands;
bind disarmed only), /diagnostics every second. Rate-limited frames to neutral at the end.
"""

import threading
from typing import TypeVar

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from std_srvs.srv import SetBool, Trigger
from swimmer_msgs.msg import JointSetpoints, ServoFrame

from swimmer_driver.nodes.servo_messages import diagnostics_message, frame_message
from swimmer_driver.servo.driver import Driver, Reply
from swimmer_driver.servo.frame_pump import WrittenFrame
from swimmer_driver.servo.parameters import ServoDriverParams
from swimmer_driver.servo.source_gate import Signature
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import DATA_QOS, SUBSCRIBER_QOS
from swimmer_model.ros.stamps import stamp_ns

PARAMS = param_specs(ServoDriverParams)
DIAGNOSTICS_PERIOD = 1.0  # [s]
DIAGNOSTICS_WHAT = 'MULTI link'  # the status is '<full node name>: MULTI link'
SOURCE_CHECK_PERIOD = 0.5  # [s] between looks at who publishes setpoints
WARN_THROTTLE = 1.0  # [s] between repeated warnings about bad setpoints or frames
FRAME_DELIVERY_TIMEOUT = 0.1  # [s] for readers to acknowledge the last frames (a gone one never)
STOP_GRACE = 4.0  # [s] after a stop signal, then the emergency stop (the runner kills at 12 s)
Response = TypeVar('Response', SetBool.Response, Trigger.Response)


class ServoDriver(Node):
    """Parameters, topics, the arm and bind services and diagnostics around a Driver."""

    def __init__(self) -> None:
        super().__init__('servo_driver')
        self.values = declare(self, PARAMS)
        log = self.get_logger()
        self.published = 0
        self.emergency = threading.Event()  # emergency_stop() took over the port
        try:
            self.driver = Driver(
                self.values,
                self.get_namespace(),
                on_written=self.publish,
                warn=log.warning,
                error=lambda line: log.error(line, throttle_duration_sec=WARN_THROTTLE),
                info=log.info,
            )
        except ValueError as error:
            raise NodeStartError(error) from None
        self.frame_pub = self.create_publisher(ServoFrame, names.SERVO_FRAMES, DATA_QOS)
        self.frame_topic = self.frame_pub.topic_name  # for the report after the context ended
        self.diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, DATA_QOS)
        self.setpoint_sub = self.create_subscription(
            JointSetpoints, names.JOINT_SETPOINTS, self.on_setpoints, SUBSCRIBER_QOS
        )
        self.create_service(SetBool, names.ARM, self.on_arm)
        self.create_service(Trigger, names.BIND, self.on_bind)
        self.create_timer(DIAGNOSTICS_PERIOD, self.on_diagnostics)
        if self.values['gait_source'] or self.values['command_key_file']:
            self.create_timer(SOURCE_CHECK_PERIOD, self.check_publishers)
        self.driver.start()

    def on_setpoints(self, msg: JointSetpoints) -> None:
        stamp, publishers = stamp_ns(msg.header.stamp), self.setpoint_sub.get_publisher_count()
        age = (self.get_clock().now().nanoseconds - stamp) * 1e-9
        signed = Signature(stamp, msg.cycle, msg.state, bytes(msg.tag))
        warning = self.driver.take_setpoint(
            msg.name, msg.gait_id, publishers, msg.position, age, msg.velocity, signed
        )
        if warning is not None:
            self.get_logger().warning(warning, throttle_duration_sec=WARN_THROTTLE)

    def check_publishers(self) -> None:
        topic = self.setpoint_sub.topic_name
        found = [(i.node_name, i.node_namespace) for i in self.get_publishers_info_by_topic(topic)]
        for name in self.driver.gate.note_publishers(found):
            self.get_logger().warning(f'{name} publishes on {topic}: its setpoints are refused')

    def answer(self, reply: Reply, response: Response) -> Response:
        """The driver's reply in the service response; its line logged."""
        response.success, response.message = reply.success, reply.message
        if reply.log:
            log = self.get_logger()
            (log.warning if reply.warn else log.info)(reply.log)
        return response

    def on_arm(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        return self.answer(self.driver.arm(request.data), response)

    def on_bind(self, _: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Bind the receiver (blocks this executor for the bind window: disarmed only)."""
        return self.answer(self.driver.bind(), response)

    def on_diagnostics(self) -> None:
        status, url = self.driver.status, self.driver.link.url
        values = status.values()
        if (warning := status.trip_warning()) is not None:
            self.get_logger().warning(warning)
        name = f'{self.get_fully_qualified_name()}: {DIAGNOSTICS_WHAT}'
        stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(diagnostics_message(stamp, name, *status.health(), url, values))

    def publish(self, written: WrittenFrame) -> None:
        """Echo a frame the pump wrote, stamped with its transmit time (on the driver's echo
        thread; not a bind frame, none after the emergency stop)."""
        if written.command is None or self.emergency.is_set():
            return
        since = Duration(seconds=self.driver.clock() - written.time)
        stamp = (self.get_clock().now() - since).to_msg()
        msg = frame_message(stamp, written.command, self.driver.names, written.sequence)
        try:
            self.frame_pub.publish(msg)
        except _rclpy.RCLError:  # the context is shutting down; shutdown() takes over the port
            return
        self.published += 1

    def shutdown(self) -> None:
        """Back to neutral with rate-limited frames (published too, while the context is up),
        close the port, give the readers FRAME_DELIVERY_TIMEOUT to acknowledge them."""
        self.driver.return_to_neutral(abandon=self.emergency.is_set)
        if not self.emergency.is_set():  # rmw_fastrtps sends from a background thread
            self.frame_pub.wait_for_all_acked(Duration(seconds=FRAME_DELIVERY_TIMEOUT))
        line = f'servo_driver: published {self.published} messages on {self.frame_topic}'
        print(line, flush=True)

    def emergency_stop(self) -> None:
        """The last resort when the process did not stop (node_main's signal thread): the
        same neutral frames, written from that thread, without ROS."""
        self.emergency.set()  # a shutdown() stuck in ROS writes nothing more
        self.driver.return_to_neutral()


def main() -> None:
    exit_now(
        run(ServoDriver, 'servo_driver', __doc__.splitlines()[0], PARAMS, stop_grace=STOP_GRACE)
    )


if __name__ == '__main__':
    main()
