"""steering node: steers a running 3-link gait toward a goal from the mocap, cycle by cycle.

At each cycle boundary (the setpoints' cycle index steps) it takes the first valid measured
base-link pose at or after the boundary plus the servos' lag (servo_lag), asks the pure
SteeringController (control.steering_controller) for the gait of the cycle after the one
starting, and publishes it on gait_modulation (the gait generator blends to it over that cycle). Its
decision goes out on steering (SteeringStatus) every cycle, its health on /diagnostics. The
goal comes from the `goal` parameter and can be replaced while swimming with the
set_steering_goal service; a bad goal is refused in one line and the current one kept. With
no valid pose within state_timeout of a boundary (mocap lost) the gait is held, said and
counted. A reached goal ramps the gait out. With command_key_file (the session's key) its
modulations are signed, so the gait generator can tell them from an outsider's. The behaviour is
swimmer_model.control.steering_loop's; this node connects it to its topics and timers.
"""

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from swimmer_msgs.msg import GaitModulation, JointSetpoints, SteeringStatus, SwimmerState
from swimmer_msgs.srv import SetSteeringGoal

from swimmer_model.config.gait import parameter_limits
from swimmer_model.config.parameters import SteeringParams
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.control.goals import parse_goal
from swimmer_model.control.steering_controller import Pool
from swimmer_model.control.steering_loop import Output, SteeringLoop
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.gait_messages import modulation_msg, spec_from_msg
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import DATA_QOS, SUBSCRIBER_QOS
from swimmer_model.ros.stamps import stamp_ns
from swimmer_model.ros.steering_messages import diagnostics_msg, status_msg
from swimmer_model.supervisor_lines import status_printer
from swimmer_model.trust.command_key import signer_from_file

PARAMS = param_specs(SteeringParams)


class Steering(Node):
    """Connects a SteeringLoop to setpoints, state, the modulation and status topics."""

    def __init__(self) -> None:
        super().__init__('steering')
        values = declare(self, PARAMS)
        try:
            robot = parameter_limits(load_robot(values['robot_config']), values)
            self.signer = signer_from_file(values['command_key_file'])
        except (ConfigError, ValueError) as error:
            raise NodeStartError(error) from None
        length, width = values['pool_length'], values['pool_width']
        pool = Pool(length, width, values['wall_margin']) if length > 0 and width > 0 else None
        goal = None
        if values['goal'].strip():
            try:
                goal = parse_goal(values['goal'], 'goal', pool)
            except ConfigError as error:
                raise NodeStartError(f'goal refused: {error}') from None
        say = status_printer('steering')
        self.loop = SteeringLoop(robot, pool, goal, values, self.get_logger(), say)
        self.mod_pub = self.create_publisher(GaitModulation, names.GAIT_MODULATION, DATA_QOS)
        self.status_pub = self.create_publisher(SteeringStatus, names.STEERING, DATA_QOS)
        self.diagnostics = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)
        self.create_subscription(
            JointSetpoints, names.JOINT_SETPOINTS, self.on_setpoints, SUBSCRIBER_QOS
        )
        self.create_subscription(SwimmerState, names.STATE, self.on_state, SUBSCRIBER_QOS)
        self.create_service(SetSteeringGoal, names.SET_STEERING_GOAL, self.on_set_goal)
        self.create_timer(0.05, lambda: self.send(self.loop.timer(self.now())))
        self.create_timer(values['diagnostics_period'], self.publish_diagnostics)
        self.get_logger().info(f'goal: {goal.text() if goal else "hold the starting heading"}')

    def now(self) -> int:
        return self.get_clock().now().nanoseconds

    def send(self, out: Output) -> None:
        """The core's output: the modulation (stamped as it goes), then the status."""
        if out.modulation is not None:
            self.mod_pub.publish(modulation_msg(out.modulation, self.now(), self.signer))
        if out.status is not None:
            self.status_pub.publish(status_msg(out.status))

    def on_setpoints(self, msg: JointSetpoints) -> None:
        stamp, spec = stamp_ns(msg.header.stamp), spec_from_msg(msg.gait)
        self.send(self.loop.setpoints(msg.gait_id, msg.cycle, msg.state, stamp, spec, self.now()))

    def on_state(self, msg: SwimmerState) -> None:
        pose = (msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta)
        self.send(self.loop.state(msg.valid, stamp_ns(msg.header.stamp), pose))

    def on_set_goal(self, request: SetSteeringGoal.Request, response: SetSteeringGoal.Response):
        response.accepted, response.message = self.loop.set_goal(request.goal)
        return response

    def publish_diagnostics(self) -> None:
        health, name = self.loop.health(), self.get_fully_qualified_name()
        self.diagnostics.publish(diagnostics_msg(health, name, self.loop.gait_id, self.now()))

    def shutdown(self) -> None:
        print(self.loop.summary(), flush=True)


def main() -> None:
    exit_now(run(Steering, 'steering', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
