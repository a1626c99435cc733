"""steering node: steers a running 3-link gait toward a goal from the mocap, cycle by cycle.

At each cycle boundary (the setpoints' cycle index steps) it takes the first valid measured
base-link pose at or after the boundary plus the servos' lag (servo_lag), asks the pure
SteeringController (swimmer_model.control.steering) for the gait of the cycle after the one
starting, and publishes it on gait_modulation (the gait generator blends to it over that cycle). Its
decision goes out on steering (SteeringStatus) every cycle, its health on /diagnostics. The
goal comes from the `goal` parameter and can be replaced while swimming with the
set_steering_goal service; a bad goal is refused in one line and the current one kept. With
no valid pose within state_timeout of a boundary (mocap lost) the gait is held, said and
counted. A reached goal ramps the gait out.
"""

import math
from dataclasses import replace

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from geometry_msgs.msg import Pose2D
from rclpy.node import Node
from rclpy.time import Time
from swimmer_msgs.msg import Gait, GaitModulation, JointSetpoints, SteeringStatus, SwimmerState
from swimmer_msgs.srv import SetSteeringGoal

from swimmer_model.config.gait import joint_limits
from swimmer_model.config.parameters import SteeringParams
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError
from swimmer_model.control.cycle_map import CycleMap, SteeredGait
from swimmer_model.control.goals import GoalConfig, parse_goal
from swimmer_model.control.steering import Decision, Pool, StayInPool, SteeringController
from swimmer_model.gaits.schedule import GaitRefused, GaitSpec, steering_offset
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import DATA_QOS, SUBSCRIBER_QOS

PARAMS = param_specs(SteeringParams)
REFUSED = 'refused: this session does not take steering goals from outside'
RUNNING = (JointSetpoints.STATE_RUNNING,)


class Steering(Node):
    """Connects a SteeringController to setpoints, state, the modulation and status topics."""

    def __init__(self) -> None:
        super().__init__('steering')
        self.values = declare(self, PARAMS)
        try:
            robot = load_robot(self.values['robot_config'])
        except ConfigError as error:
            raise NodeStartError(error) from None
        limits = {}
        for key in ('lower', 'upper', 'max_rate'):
            given = [float(v) for v in self.values[key]]
            limits[key] = [] if given == [0.0] else given  # ROS's placeholder for "none"
        self.robot = joint_limits(robot, **limits)
        length, width = self.values['pool_length'], self.values['pool_width']
        self.pool = (
            Pool(length, width, self.values['wall_margin']) if length > 0 and width > 0 else None
        )
        self.goal_config: GoalConfig | None = None
        if self.values['goal'].strip():
            try:
                self.goal_config = parse_goal(self.values['goal'], 'goal', self.pool)
            except ConfigError as error:
                raise NodeStartError(f'goal refused: {error}') from None
        self.controller: SteeringController | None = None
        self.gait_id = ''
        self.gait_note = ''  # why the current gait is not steered, if it is not
        self.cycle = -1
        self.start_pose: tuple[float, float, float] | None = None  # first steered boundary
        self.pending: tuple[int, int] | None = None  # (cycle, boundary stamp [ns])
        self.stopped = False
        self.last: SteeringStatus | None = None
        self.decisions = self.held = self.refused_goals = self.errors = 0
        self.mod_pub = self.create_publisher(GaitModulation, names.GAIT_MODULATION, DATA_QOS)
        self.status_pub = self.create_publisher(SteeringStatus, names.STEERING, DATA_QOS)
        self.diagnostics = self.create_publisher(DiagnosticArray, names.DIAGNOSTICS, 10)
        self.create_subscription(
            JointSetpoints, names.JOINT_SETPOINTS, self.on_setpoints, SUBSCRIBER_QOS
        )
        self.create_subscription(SwimmerState, names.STATE, self.on_state, SUBSCRIBER_QOS)
        self.create_service(SetSteeringGoal, names.SET_STEERING_GOAL, self.on_set_goal)
        self.create_timer(0.05, self.on_timer)
        self.create_timer(self.values['diagnostics_period'], self.publish_diagnostics)
        goal = self.goal_config.text() if self.goal_config else 'hold the starting heading'
        self.get_logger().info(f'goal: {goal}')

    # -- the gait -------------------------------------------------------------------------
    def setup(self, msg: JointSetpoints) -> None:
        """A new gait on the setpoints: a controller for it, or the reason it is not steered."""
        self.gait_id, self.controller, self.pending, self.stopped = msg.gait_id, None, None, False
        self.start_pose = None
        self.cycle = msg.cycle
        gait: Gait = msg.gait
        if not msg.gait_id:
            self.gait_note = 'idle'
            return
        if gait.family != Gait.FAMILY_HARMONIC_3LINK:
            self.gait_note = f'gait {msg.gait_id} is not a 3-link harmonic gait: not steered'
            self.get_logger().warning(self.gait_note)
            return
        spec = GaitSpec('harmonic_3link', gait.amplitude, gait.frequency, gait.phase, gait.offset)
        approach = self.values['approach_amplitude']
        try:
            max_offset = steering_offset(spec, self.robot, self.values['max_offset'], approach)
            steered = SteeredGait('harmonic_3link', 2, gait.amplitude, gait.phase, 0.0, 1)
            cycle_map = CycleMap(self.robot.swimmer, steered, max_offset)
            approach_map = (
                CycleMap(self.robot.swimmer, replace(steered, amplitude=approach), max_offset)
                if approach > 0.0
                else None
            )
        except (GaitRefused, ValueError) as error:
            why = f'{error.key}: {error}' if isinstance(error, GaitRefused) else str(error)
            self.gait_note = f'gait {msg.gait_id} not steered: {why}'
            self.get_logger().error(self.gait_note)
            return
        # the goal in force once the start pose is known (apply_goal)
        self.controller = SteeringController(cycle_map, StayInPool(), self.pool, approach_map)
        self.gait_note = ''
        slow = f', amplitude {approach:g} rad near targets' if approach_map else ''
        self.get_logger().info(
            f'steering {msg.gait_id}: offsets within +-{max_offset:.3f} rad, '
            f'turns up to {math.degrees(cycle_map.turn_range()[1]):.2f} deg per cycle{slow}'
        )

    def on_setpoints(self, msg: JointSetpoints) -> None:
        if msg.gait_id != self.gait_id:
            self.setup(msg)
            return
        if msg.cycle == self.cycle:
            return
        self.cycle = msg.cycle
        if self.controller is None or self.stopped or msg.state not in RUNNING:
            return
        if self.pending is not None:  # the last boundary got no pose before this one
            self.hold(self.pending[0], 'the next boundary came first')
        lag = round(self.values['servo_lag'] * 1e9)
        self.pending = (msg.cycle, _ns(msg.header.stamp) + lag)

    def on_state(self, msg: SwimmerState) -> None:
        if not msg.valid:
            return
        stamp = _ns(msg.header.stamp)
        pose = (msg.body_pose.x, msg.body_pose.y, msg.body_pose.theta)
        if not all(math.isfinite(v) for v in pose):
            return
        if self.pending is not None and stamp >= self.pending[1]:
            cycle, boundary = self.pending
            self.pending = None
            self.decide(cycle, boundary, pose)

    def on_timer(self) -> None:
        if self.pending is None:
            return
        cycle, boundary = self.pending
        late = (self.get_clock().now().nanoseconds - boundary) * 1e-9
        if late > self.values['state_timeout']:
            self.pending = None
            self.hold(cycle, f'no valid pose within {self.values["state_timeout"]:g} s')

    # -- decisions ------------------------------------------------------------------------
    def apply_goal(self) -> None:
        """Give the controller the goal in force (the start pose known)."""
        if self.controller is None or self.start_pose is None:
            return
        config = self.goal_config
        if config is None:  # hold the heading it starts with
            travel = self.start_pose[2] + self.controller.cycle_map.travel_angle()
            config = parse_goal({'mode': 'heading', 'heading': _wrap(travel)}, 'goal')
            self.goal_config = config
            self.get_logger().info(f'goal: {config.text()}')
        self.controller.set_goal(config.goal(self.start_pose))

    def decide(self, cycle: int, boundary: int, pose: tuple[float, float, float]) -> None:
        controller = self.controller
        if self.start_pose is None:  # the first steered boundary: the start (the shape at a
            self.start_pose = pose  # boundary is the same every cycle, not so the ramp's)
            self.apply_goal()
        try:
            decision = controller.decide(pose)
        except Exception as error:  # never crash the session: hold, say so, count it
            self.errors += 1
            self.get_logger().error(
                f'cycle {cycle}: the controller failed ({type(error).__name__}: {error}); '
                'holding the gait'
            )
            controller.hold()
            self.publish_status(cycle, boundary, pose, None, held=True, mode='error')
            return
        self.decisions += 1
        modulation = GaitModulation(gait_id=self.gait_id, cycle=cycle + 1)
        modulation.header.stamp = self.get_clock().now().to_msg()
        if decision.gait is None:
            modulation.stop = True
            self.stopped = True
            self.get_logger().info(f'cycle {cycle}: {decision.mode}; ramping the gait out')
        else:
            gait = decision.gait
            modulation.amplitude = float(gait.amplitude)
            modulation.phase = float(gait.phase * gait.direction)
            modulation.offset = float(gait.offset)
        self.mod_pub.publish(modulation)
        self.publish_status(cycle, boundary, pose, decision, modulation=modulation)

    def hold(self, cycle: int, why: str) -> None:
        """No pose for this boundary: the gait stays as it is; said and counted."""
        self.held += 1
        if self.controller is not None:
            self.controller.hold()
        self.get_logger().warning(
            f'cycle {cycle}: {why} (mocap lost?): holding the gait ({self.held} held so far)'
        )
        self.publish_status(cycle, _ns_now(self), None, None, held=True, mode='held')

    def publish_status(
        self,
        cycle: int,
        boundary: int,
        pose: tuple[float, float, float] | None,
        decision: Decision | None,
        held: bool = False,
        mode: str = '',
        modulation: GaitModulation | None = None,
    ) -> None:
        msg = SteeringStatus(
            gait_id=self.gait_id,
            cycle=cycle,
            target_cycle=cycle + 1,
            goal=self.goal_config.text() if self.goal_config else '',
            held=held,
            mode=decision.mode if decision else mode,
        )
        msg.header.stamp = Time(nanoseconds=boundary).to_msg()
        if pose is not None:
            msg.pose = Pose2D(x=pose[0], y=pose[1], theta=pose[2])
        if decision is not None:
            msg.target = [float(v) for v in decision.target]
            msg.heading_error = float(decision.heading_error)
            msg.bias = float(decision.bias)
            msg.stride_scale = float(decision.stride_scale)
            msg.clearance = float(decision.clearance)
        else:
            msg.heading_error = msg.bias = msg.clearance = math.nan
            msg.stride_scale = math.nan
        if modulation is not None:
            msg.amplitude, msg.phase, msg.offset = (
                modulation.amplitude,
                modulation.phase,
                modulation.offset,
            )
            msg.stop = modulation.stop
        self.status_pub.publish(msg)
        self.last = msg

    # -- the goal service and diagnostics -------------------------------------------------
    def on_set_goal(self, request: SetSteeringGoal.Request, response: SetSteeringGoal.Response):
        response.accepted = False
        if not self.values['allow_external_commands']:
            self.refused_goals += 1
            response.message = REFUSED
        elif self.stopped:
            self.refused_goals += 1
            response.message = 'refused: the goal was reached and the gait is ramping out'
        else:
            try:
                config = parse_goal(request.goal, 'set_steering_goal', self.pool)
                if config.needs_start and self.start_pose is None and self.controller:
                    config.goal(None)  # says the start is not known yet
                self.goal_config = config
                self.apply_goal()
                response.accepted = True
                response.message = f'goal: {config.text()}'
            except (ConfigError, ValueError) as error:
                self.refused_goals += 1
                response.message = f'refused: {error}'
        log = self.get_logger().info if response.accepted else self.get_logger().warning
        log(f'set_steering_goal: {response.message}')
        return response

    def publish_diagnostics(self) -> None:
        last = self.last
        if self.errors:
            level, message = DiagnosticStatus.ERROR, f'{self.errors} controller failures'
        elif self.gait_note and self.gait_id:
            level, message = DiagnosticStatus.WARN, self.gait_note
        elif last is not None and last.held:
            level, message = DiagnosticStatus.WARN, 'holding the gait: no valid pose'
        else:
            level, message = DiagnosticStatus.OK, last.mode if last else 'waiting for a gait'
        values = {
            'gait_id': self.gait_id,
            'goal': self.goal_config.text() if self.goal_config else '',
            'mode': last.mode if last else '',
            'decisions': self.decisions,
            'held_cycles': self.held,
            'refused_goals': self.refused_goals,
            'heading_error_deg': f'{math.degrees(last.heading_error):.2f}' if last else '',
            'turn_bias_deg_per_cycle': f'{math.degrees(last.bias):.3f}' if last else '',
        }
        status = DiagnosticStatus(
            level=level,
            name=self.get_fully_qualified_name(),
            message=message,
            hardware_id=self.gait_id,
            values=[KeyValue(key=k, value=str(v)) for k, v in values.items()],
        )
        array = DiagnosticArray(status=[status])
        array.header.stamp = self.get_clock().now().to_msg()
        self.diagnostics.publish(array)

    def shutdown(self) -> None:
        print(
            f'steering: {self.decisions} decisions, {self.held} cycles held, '
            f'{self.refused_goals} goals refused',
            flush=True,
        )


def _ns(stamp) -> int:
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _ns_now(node: Node) -> int:
    return node.get_clock().now().nanoseconds


def _wrap(angle: float) -> float:
    return math.atan2(math.sin(angle), math.cos(angle))


def main() -> None:
    exit_now(run(Steering, 'steering', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
