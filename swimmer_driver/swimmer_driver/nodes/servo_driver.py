"""servo_driver node: joint setpoints in, MULTI frames to the RF module on a fixed period.

Setpoints from joint_setpoints (relative to the node's namespace) go to a `ServoDriverCore`
(calibration, joint and rate limits, watchdog, arming); a dedicated thread sleeps to absolute
deadlines, writes the core's next frame to the serial port (any pyserial URL; 100000 baud
8E2) and publishes what it wrote on servo_frames. Starts disarmed (neutral) unless
arm_on_start; the arm service arms and disarms, when allow_external_commands; the bind
service (disarmed, same rule) binds the receiver: bind frames for the bind window, then
normal ones, answering whether the module reported the receiver's bind response. Survives the
port going away: the link retries with backoff, and frames resume by a ramp from the pose
the receiver holds.

One setpoint source: with gait_source set (a session's run id), only setpoints whose gait id
is that source's ('<gait_source>/...') move the servos; an idle setpoint (no gait id) is
taken only while the session's gait generator is the topic's one publisher. Everything
refused is counted and reported on /diagnostics.
"""

from __future__ import annotations

import math
import threading
import time
from typing import TypeVar

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.duration import Duration
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.time import Time
from std_srvs.srv import SetBool, Trigger
from swimmer_msgs.msg import JointSetpoints, ServoFrame

from swimmer_driver.servo.bind import BindOutcome, BindRequests
from swimmer_driver.servo.calibration import load_calibration
from swimmer_driver.servo.core import DropReason, FailsafePose, FrameCommand, ServoDriverCore
from swimmer_driver.servo.multi import MultiFrame, MultiFrameError, encode_frame
from swimmer_driver.servo.parameters import ServoDriverParams, neutral_frame
from swimmer_driver.servo.serial_link import FrameScheduler, SerialLink
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import DATA_QOS, SUBSCRIBER_QOS
from swimmer_model.ros.stamps import stamp_ns

PARAMS = param_specs(ServoDriverParams)
SETPOINT_TOPIC = names.JOINT_SETPOINTS
FRAME_TOPIC = names.SERVO_FRAMES
DIAGNOSTICS_PERIOD = 1.0  # [s]
DIAGNOSTICS_WHAT = 'MULTI link'  # the status is '<full node name>: MULTI link'
SOURCE_CHECK_PERIOD = 0.5  # [s] between looks at who publishes setpoints
WARN_THROTTLE = 1.0  # [s] between repeated warnings about bad setpoints or frames
SHUTDOWN_NEUTRAL_FRAMES = 5  # consecutive neutral frames written before the port is closed
SHUTDOWN_TIMEOUT = 1.0  # [s] longest time spent returning to neutral at shutdown
# [s] longest wait for the readers to acknowledge the last frames (a reader that is already
# gone never does; a longer wait held every session stop up by it)
FRAME_DELIVERY_TIMEOUT = 0.1
STOP_GRACE = 4.0  # [s] after a stop signal, then the emergency stop (the runner kills at 12 s)
Reply = TypeVar('Reply', SetBool.Response, Trigger.Response)  # a service response


class ServoDriver(Node):
    """Wires parameters, the setpoint topic, the arm service and diagnostics to a
    ServoDriverCore; a frame thread writes frames on deadlines and echoes them."""

    def __init__(self) -> None:
        super().__init__('servo_driver')
        self.values = declare(self, PARAMS)
        for name in ('calibration', 'port'):
            if not self.values[name]:
                raise NodeStartError(f'parameter {name} is required')
        try:
            self.calibration = load_calibration(self.values['calibration'])
            self.template = neutral_frame(self.calibration, self.values)
            failsafe = FailsafePose(self.values['failsafe_pose'])
        except ValueError as error:
            raise NodeStartError(error) from None
        highest = max(j.channel for j in self.calibration.joints)
        if highest >= self.values['dsm_channels']:
            raise NodeStartError(
                f'{self.calibration.source}: channel {highest} needs dsm_channels >= {highest + 1}'
            )
        self.names = list(self.calibration.names)
        self.limits = self.calibration.channel_limits()
        self.core = ServoDriverCore(
            self.calibration,
            watchdog_timeout=self.values['watchdog_timeout'],
            frame_period=self.values['frame_period'],
            failsafe=failsafe,
            failsafe_timeout=self.values['failsafe_timeout'],
        )
        self.binds = BindRequests()
        self.link = SerialLink(
            self.values['port'], report=self.get_logger().warning, on_input=self.binds.receive
        )
        if not self.link.open():
            raise NodeStartError(f'cannot open port {self.link.url}: {self.link.last_error}')
        self.scheduler = FrameScheduler(self.values['frame_period'])
        self.published = 0
        self.dropped_names = 0
        self.refused_arm = 0
        self.refused_bind = 0
        self.foreign_publishers: set[str] = set()
        self.source = self.values['gait_source']
        self.reported_trips = 0
        self.last_rate_sample = (time.monotonic(), 0)
        self.frame_pub = self.create_publisher(ServoFrame, FRAME_TOPIC, DATA_QOS)
        self.frame_topic = self.frame_pub.topic_name  # for the report after the context ended
        self.diag_pub = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, DATA_QOS)
        self.setpoint_sub = self.create_subscription(
            JointSetpoints, SETPOINT_TOPIC, self.on_setpoints, SUBSCRIBER_QOS
        )
        self.setpoint_topic = self.setpoint_sub.topic_name
        self.create_service(SetBool, names.ARM, self.on_arm)
        self.create_service(Trigger, names.BIND, self.on_bind)
        self.create_timer(DIAGNOSTICS_PERIOD, self.on_diagnostics)
        if self.source:
            self.create_timer(SOURCE_CHECK_PERIOD, self.check_publishers)
        if self.values['arm_on_start']:
            self.core.arm()
        self.get_logger().info(
            f'{"armed" if self.core.armed else "disarmed"}, {len(self.names)} joints on '
            f'{self.link.url}, a frame every {self.values["frame_period"]} s'
        )
        self.stop = threading.Event()
        self.emergency = threading.Event()  # emergency_stop() took over the port
        self.thread = threading.Thread(target=self.frame_loop, name='servo-frames', daemon=True)
        self.thread.start()

    # --- executor thread ---------------------------------------------------------------

    def on_setpoints(self, msg: JointSetpoints) -> None:
        """Hand the positions and rates to the core; stamps become core-clock times by their
        age (negative for a setpoint published ahead of its time)."""
        if msg.name and list(msg.name) != self.names:
            self.dropped_names += 1
            self.warn(f'setpoint dropped: joints {list(msg.name)} are not {self.names}')
            return
        refused = self.refusal(msg)
        if refused is not None:
            self.core.refuse(refused)
            self.warn(f'setpoint refused: {refused.value} (gait id {msg.gait_id!r})')
            return
        age = (self.get_clock().now().nanoseconds - stamp_ns(msg.header.stamp)) * 1e-9
        result = self.core.submit(msg.position, time.monotonic() - age, msg.velocity)
        if not result.accepted:
            self.warn(f'setpoint dropped: {result.reason.value}')
        elif result.clamped:
            self.warn(f'setpoint clamped to the joint limits ({result.clamped} joints)')

    def refusal(self, msg: JointSetpoints) -> DropReason | None:
        """Why a setpoint is not the session's, or None when it is (or no source is set)."""
        if not self.source:
            return None
        if msg.gait_id:
            return None if msg.gait_id.startswith(f'{self.source}/') else DropReason.FOREIGN_GAIT
        # An idle setpoint names no gait: only trusted while nobody else publishes. The count
        # of matched publishers is current before any outsider's message can arrive.
        alone = self.setpoint_sub.get_publisher_count() <= 1 and not self.foreign_publishers
        return None if alone else DropReason.FOREIGN_PUBLISHER

    def check_publishers(self) -> None:
        """Note every setpoint publisher that is not the session's gait generator."""
        own = (self.values['setpoint_publisher'], self.get_namespace())
        found = {
            f'{info.node_namespace.rstrip("/")}/{info.node_name}'
            for info in self.get_publishers_info_by_topic(self.setpoint_topic)
            if (info.node_name, info.node_namespace) != own
        }
        for name in sorted(found - self.foreign_publishers):
            self.get_logger().warning(
                f'{name} publishes on {self.setpoint_topic}: its setpoints are refused'
            )
        self.foreign_publishers = found

    def warn(self, text: str) -> None:
        self.get_logger().warning(text, throttle_duration_sec=WARN_THROTTLE)

    def refuse_outside(self, response: Reply, what: str, call: str) -> Reply:
        """Refuse a `what` request from outside the session (allow_external_commands false):
        one warning line, the response says why."""
        response.success = False
        response.message = (
            f'refused: this session does not take {what} requests from outside '
            '(ros.allow_external_commands)'
        )
        self.get_logger().warning(f'{call} {response.message}')
        return response

    def on_arm(self, request: SetBool.Request, response: SetBool.Response) -> SetBool.Response:
        if not self.values['allow_external_commands']:
            self.refused_arm += 1
            return self.refuse_outside(response, 'arm', f'arm({request.data})')
        if request.data:
            self.core.arm()
        else:
            self.core.disarm()
        response.success = True
        response.message = 'armed' if request.data else 'disarmed: returning to neutral'
        self.get_logger().info(response.message)
        return response

    def on_bind(self, _: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        """Bind the receiver (blocks this executor for the bind window: disarmed only)."""
        if not self.values['allow_external_commands']:
            self.refused_bind += 1
            return self.refuse_outside(response, 'bind', 'bind')
        if self.core.armed or self.binds.active:
            response.success = False
            response.message = (
                'armed: disarm (arm false) first'
                if self.core.armed
                else ('a bind is already running')
            )
            return response
        self.binds.begin(self.template, time.monotonic())
        plan = self.binds.plan
        done = self.binds.wait(plan.window + plan.listen + 2.0)
        response.success = done is not None and done.outcome is BindOutcome.ANSWERED
        response.message = done.message if done is not None else 'bind did not finish'
        self.get_logger().info(f'bind: {response.message}')
        return response

    def on_diagnostics(self) -> None:
        values = self.diagnostic_values()
        if values['watchdog_trips'] > self.reported_trips:
            self.reported_trips = values['watchdog_trips']
            self.get_logger().warning(
                f'setpoint watchdog: no setpoint for {self.values["watchdog_timeout"]} s, '
                'returning to neutral'
            )
        level, message = self.health()
        status = DiagnosticStatus(
            level=level,
            name=f'{self.get_fully_qualified_name()}: {DIAGNOSTICS_WHAT}',
            message=message,
            hardware_id=self.link.url,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diag_pub.publish(array)

    def diagnostic_values(self) -> dict[str, bool | int | float]:
        """State, counters and the frame rate [Hz] since the previous call."""
        now, written = time.monotonic(), self.link.counters.frames_written
        then, written_then = self.last_rate_sample
        self.last_rate_sample = (now, written)
        counters = self.core.counters.as_dict()
        counters['drops_joint_names'] = self.dropped_names
        counters['drops'] += self.dropped_names
        counters['refused_arm_requests'] = self.refused_arm
        counters['refused_bind_requests'] = self.refused_bind
        counters['foreign_publishers'] = len(self.foreign_publishers)
        link = self.link.counters
        return {
            'armed': self.core.armed,
            'connected': self.link.connected,
            'frame_rate': round((written - written_then) / (now - then), 2),
            **counters,
            'frames_written': written,
            'port_losses': link.write_errors,
            'open_failures': link.open_failures,
            'reconnects': link.reconnects,
            'missed_deadlines': self.scheduler.missed,
            'setpoint_age': round(self.core.setpoint_age(), 3),
        }

    def health(self) -> tuple[bytes, str]:
        """Diagnostic level and one-line message for the current state."""
        if not self.link.connected:
            return DiagnosticStatus.ERROR, f'port down: {self.link.last_error}'
        if self.foreign_publishers:
            names = ', '.join(sorted(self.foreign_publishers))
            return DiagnosticStatus.WARN, f'refusing setpoints from {names}'
        if not self.core.armed:
            return DiagnosticStatus.OK, 'disarmed: neutral'
        if self.core.setpoint_age() > self.values['watchdog_timeout']:
            return DiagnosticStatus.WARN, 'armed, no fresh setpoints: neutral'
        return DiagnosticStatus.OK, 'armed, following setpoints'

    # --- frame thread ------------------------------------------------------------------

    def frame_loop(self) -> None:
        """Until stopped: wait for the deadline, write the next frame, publish what was written."""
        while True:
            self.scheduler.wait()
            if self.stop.is_set():
                return
            command = self.core.next_frame()
            bind_frame = self.binds.frame(time.monotonic())
            if bind_frame is not None:  # binding: the bind sequence's frames go out instead
                self.write_frame(bind_frame)
                continue
            stamp = self.get_clock().now()
            if self.write(command):
                self.publish(command, stamp)

    def write(self, command: FrameCommand) -> bool:
        """Encode and send one frame; whether it went out."""
        return self.write_frame(self.template.with_channels(command.channels))

    def write_frame(self, frame: MultiFrame) -> bool:
        try:
            data = encode_frame(frame, self.limits)
        except MultiFrameError as error:  # the last guard: never a value outside the limits
            self.get_logger().error(f'frame refused: {error}', throttle_duration_sec=WARN_THROTTLE)
            return False
        ok = self.link.write(data)
        self.core.record_write(ok, time.monotonic())
        return ok

    def publish(self, command: FrameCommand, stamp: Time) -> None:
        msg = ServoFrame(
            armed=command.armed,
            joint_names=self.names,
            commanded=list(command.commanded_angles),
            channels=list(command.channels),
            sequence=self.link.counters.frames_written,
        )
        msg.header.stamp = stamp.to_msg()
        try:
            self.frame_pub.publish(msg)
        except _rclpy.RCLError:  # the context is shutting down; shutdown() takes over the port
            return
        self.published += 1

    # --- after spin (the context may be gone: serial I/O only) -------------------------

    def shutdown(self) -> None:
        """Stop the frame thread, return to neutral with rate-limited frames (published too,
        while the context is up), close the port."""
        self.return_to_neutral(publish=True)
        print(
            f'servo_driver: published {self.published} messages on {self.frame_topic}', flush=True
        )

    def emergency_stop(self) -> None:
        """The last resort when the process did not stop (node_main's signal thread): the
        same neutral frames, written from that thread, without ROS."""
        self.emergency.set()  # a shutdown() stuck in ROS writes nothing more
        self.return_to_neutral(publish=False)

    def return_to_neutral(self, publish: bool) -> None:
        """Stop the frame thread; rate-limited frames to neutral, SHUTDOWN_NEUTRAL_FRAMES of
        them; close the port."""
        self.stop.set()
        self.thread.join(timeout=SHUTDOWN_TIMEOUT)
        self.core.disarm()
        neutral = self.calibration.neutral_channels()
        streak = 0
        for _ in range(math.ceil(SHUTDOWN_TIMEOUT / self.scheduler.period)):
            self.scheduler.wait()
            if publish and self.emergency.is_set():
                return
            command = self.core.next_frame()
            stamp = self.get_clock().now() if publish else None
            written = self.write(command)
            if written and publish:
                self.publish(command, stamp)  # the recorder, stopped after us, keeps them
            streak = streak + 1 if written and command.channels == neutral else 0
            if streak == SHUTDOWN_NEUTRAL_FRAMES:
                break
        self.link.close()
        if publish:  # rmw_fastrtps sends from a background thread: let it deliver them
            self.frame_pub.wait_for_all_acked(Duration(seconds=FRAME_DELIVERY_TIMEOUT))


def main() -> None:
    exit_now(
        run(ServoDriver, 'servo_driver', __doc__.splitlines()[0], PARAMS, stop_grace=STOP_GRACE)
    )


if __name__ == '__main__':
    main()
