"""gait_generator node: publishes the active gait's joint setpoints on joint_setpoints.

Gaits come from parameters (started at launch with autostart) or from the set_gait service
(names relative to the node's namespace). Frequency changes apply live with a continuous
phase; any other gait parameter starts the new gait after the current one ramps out. In a
session that does not allow external commands (allow_external_commands false), set_gait
requests and gait parameter changes from outside are refused. A running 3-link harmonic gait
takes per-cycle modulations on gait_modulation (the steering node's): applied at their
cycle's start and blended over it, or refused with one line and counted (a past cycle,
another gait, not finite, beyond the limits); with command_key_file (the session's key) it
signs its setpoints and applies only modulations signed with that key, the others refused
(said once, counted, WARN on /diagnostics). With lag_compensation it measures the servos'
response each whole running cycle (the state's raw joint angles against its own commands)
and leads the commands to cancel it (gaits.lead), the estimate kept in servo_lag_file for
the next session; a lead beyond the limits is refused in one line. Follows ROS time, so it
runs under use_sim_time. The behaviour is swimmer_model.gait_generator.command's; this node connects
it to its parameters, topics, service and timer.
"""

import math

from diagnostic_msgs.msg import DiagnosticArray
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from swimmer_msgs.msg import GaitModulation, JointSetpoints, SwimmerState
from swimmer_msgs.srv import SetGait

from swimmer_model.config.gait import GaitConfig, parameter_limits
from swimmer_model.config.parameters import GaitGeneratorParams
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.gait_generator.command import GaitCommands
from swimmer_model.gaits.families import GAIT_FAMILIES
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.gait_messages import SetpointMessages, gait_from_msg, modulation_from_msg
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import DATA_QOS, SUBSCRIBER_QOS
from swimmer_model.ros.stamps import stamp_ns, stamp_seconds
from swimmer_model.ros.steering_messages import diagnostics_msg
from swimmer_model.supervisor_lines import status_printer

PARAMS = param_specs(GaitGeneratorParams) + param_specs(GaitConfig, {'family': GAIT_FAMILIES[0]})
TOPIC = names.JOINT_SETPOINTS
DIAGNOSTICS_PERIOD = 1.0  # [s]


class GaitGenerator(Node):
    """Steps the GaitCommands core on a timer and publishes JointSetpoints."""

    def __init__(self) -> None:
        super().__init__('gait_generator')
        values = declare(self, PARAMS)
        try:
            self.robot = parameter_limits(load_robot(values['robot_config']), values)
        except (ConfigError, ValueError) as error:
            raise NodeStartError(error) from None
        try:
            say = status_printer('gait_generator')
            self.core = GaitCommands(self.robot, values, self.get_logger(), say)
        except ConfigError as error:
            raise NodeStartError(f'gait refused: {error}') from None
        except ValueError as error:  # the command key file
            raise NodeStartError(error) from None
        self.messages = SetpointMessages(self.robot.joint_names, self.core.signer)
        self.pub = self.create_publisher(JointSetpoints, TOPIC, DATA_QOS)
        self.diagnostics = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)
        self.create_subscription(
            GaitModulation, names.GAIT_MODULATION, self.on_modulation, SUBSCRIBER_QOS
        )
        self.create_service(SetGait, names.SET_GAIT, self.on_set_gait)
        self.add_on_set_parameters_callback(self.on_parameters)
        try:
            self.core.start_lead()
        except (ConfigError, ValueError) as error:
            raise NodeStartError(error) from None
        if self.core.lag is not None:
            self.create_subscription(SwimmerState, names.STATE, self.on_state, SUBSCRIBER_QOS)
        self.create_timer(1.0 / values['rate'], self.on_timer)
        self.create_timer(DIAGNOSTICS_PERIOD, self.publish_diagnostics)

    def on_modulation(self, msg: GaitModulation) -> None:
        self.core.modulate(modulation_from_msg(msg), stamp_ns(msg.header.stamp), bytes(msg.tag))

    def publish_diagnostics(self) -> None:
        health, now = self.core.health(), self.get_clock().now().nanoseconds
        name = self.get_fully_qualified_name()
        self.diagnostics.publish(diagnostics_msg(health, name, self.core.last_gait_id, now))

    def on_state(self, msg: SwimmerState) -> None:
        yaws = [link.yaw if link.valid else math.nan for link in msg.links_raw]
        self.core.measure(stamp_seconds(msg.header.stamp), msg.latency, yaws)

    def on_timer(self) -> None:
        now = self.get_clock().now().nanoseconds
        point = self.core.tick(now * 1e-9, self.pub.get_subscription_count)
        self.pub.publish(self.messages.msg(point, now))

    def on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        reason = self.core.set_parameters({p.name: p.value for p in params})
        if reason is None:
            return SetParametersResult(successful=True)
        return SetParametersResult(successful=False, reason=reason)

    def on_set_gait(self, request: SetGait.Request, response: SetGait.Response):
        reply = self.core.set_gait(request.command, gait_from_msg(request.gait))
        response.accepted, response.message = reply.accepted, reply.message
        if reply.gait_id:
            response.gait_id = reply.gait_id
        return response

    def shutdown(self) -> None:
        for line in (self.core.save_servo_lag(), self.core.summary(self.pub.topic_name)):
            if line is not None:
                print(line, flush=True)


def main() -> None:
    exit_now(run(GaitGenerator, 'gait_generator', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
