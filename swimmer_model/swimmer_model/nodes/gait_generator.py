"""gait_generator node: publishes the active gait's joint setpoints on joint_setpoints.

Gaits come from parameters (started at launch with autostart) or from the set_gait service
(names relative to the node's namespace). Frequency changes apply live with a continuous
phase; any other gait parameter starts the new gait after the current one ramps out. In a
session that does not allow external commands (allow_external_commands false), set_gait
requests and gait parameter changes from outside are refused. Follows ROS time, so it runs
under use_sim_time.
"""

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from swimmer_msgs.msg import Gait, JointSetpoints
from swimmer_msgs.srv import SetGait

from swimmer_model.config.robot import RobotConfigError, load_robot
from swimmer_model.gaits.schedule import (
    FAMILIES,
    GaitRefused,
    GaitSchedule,
    GaitSpec,
    check_feasible,
)
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import ParamSpec, declare
from swimmer_model.ros.qos import DATA_QOS

PARAMS = (
    ParamSpec('robot_config', '', 'robot YAML (geometry, joint names and limits)', read_only=True),
    ParamSpec('rate', 50.0, 'setpoint rate [Hz]', 1.0, 200.0, read_only=True),
    ParamSpec('autostart', False, 'start the gait of the parameters at once', read_only=True),
    ParamSpec(
        'autostart_subscribers',
        0,
        'with autostart, wait until this many subscribers '
        '(driver, model, recorder) have matched, so none misses the first cycle',
        0,
        100,
        read_only=True,
    ),
    ParamSpec(
        'source',
        '',
        "prefix of the gait ids, '<source>/<family>-<n>' (a session sets its run id)",
        read_only=True,
    ),
    ParamSpec(
        'allow_external_commands',
        True,
        'accept set_gait requests and gait parameter changes (false in a session)',
        read_only=True,
    ),
    ParamSpec('family', 'harmonic_3link', f'gait family, one of {", ".join(FAMILIES)}'),
    ParamSpec('amplitude', 0.78, 'eps or A [rad]', 0.0, 3.14159),
    ParamSpec('frequency', 0.25, 'gait frequency [Hz]', 0.01, 5.0),
    ParamSpec('phase', 0.25, 'phi [rad]', -6.28319, 6.28319),
    ParamSpec('offset', 0.0, 'gamma, the 3-link offset [rad]', -3.14159, 3.14159),
    ParamSpec('amplitudes', [0.0], 'per-joint amplitudes of the harmonic family [rad]'),
    ParamSpec('phases', [0.0], 'per-joint phases of the harmonic family [rad]'),
    ParamSpec('offsets', [0.0], 'per-joint offsets of the harmonic family [rad]'),
    ParamSpec('ramp_cycles', 1, 'whole cycles to ramp the amplitude in and out', 0, 20),
    ParamSpec('cycles', 0, 'cycles at full amplitude, 0 = until stopped', 0, 1000000),
)
GAIT_KEYS = (
    'family',
    'amplitude',
    'frequency',
    'phase',
    'offset',
    'amplitudes',
    'phases',
    'offsets',
    'ramp_cycles',
    'cycles',
)
TOPIC = names.JOINT_SETPOINTS
REFUSED = 'refused: this session does not take gait commands from outside'


def spec_from_values(values: dict) -> GaitSpec:
    """A GaitSpec from parameter values (the per-joint arrays only for the harmonic family)."""
    harmonic = values['family'] == 'harmonic'
    return GaitSpec(
        family=values['family'],
        amplitude=values['amplitude'],
        frequency=values['frequency'],
        phase=values['phase'],
        offset=values['offset'],
        amplitudes=tuple(values['amplitudes']) if harmonic else (),
        phases=tuple(values['phases']) if harmonic else (),
        offsets=tuple(values['offsets']) if harmonic else (),
        ramp_cycles=values['ramp_cycles'],
        cycles=values['cycles'],
    )


def spec_from_msg(gait: Gait) -> GaitSpec:
    """A GaitSpec from a swimmer_msgs/Gait."""
    if gait.family >= len(FAMILIES):
        raise GaitRefused(f'unknown gait family {gait.family}')
    return GaitSpec(
        family=FAMILIES[gait.family],
        amplitude=gait.amplitude,
        frequency=gait.frequency,
        phase=gait.phase,
        offset=gait.offset,
        amplitudes=tuple(gait.amplitudes),
        phases=tuple(gait.phases),
        offsets=tuple(gait.offsets),
        ramp_cycles=gait.ramp_cycles,
        cycles=gait.cycles,
    )


class GaitGenerator(Node):
    """Steps a GaitSchedule on a timer and publishes JointSetpoints."""

    def __init__(self) -> None:
        super().__init__('gait_generator')
        self.values = declare(self, PARAMS)
        try:
            self.robot = load_robot(self.values['robot_config'])
        except RobotConfigError as error:
            raise NodeStartError(error) from None
        self.schedule = GaitSchedule(self.robot, source=self.values['source'])
        self.refused_commands = 0
        self.published = 0
        self.pub = self.create_publisher(JointSetpoints, TOPIC, DATA_QOS)
        self.create_service(SetGait, names.SET_GAIT, self.on_set_gait)
        self.add_on_set_parameters_callback(self.on_parameters)
        self.pending_start = None
        if self.values['autostart']:
            self.pending_start = spec_from_values(self.values)
            try:
                check_feasible(self.pending_start, self.robot)
            except GaitRefused as error:
                raise NodeStartError(f'gait refused: {error}') from None
        self.create_timer(1.0 / self.values['rate'], self.on_timer)

    def start_when_subscribed(self) -> None:
        """Start the autostart gait once enough subscribers have matched."""
        wanted = self.values['autostart_subscribers']
        if self.pub.get_subscription_count() < wanted:
            self.get_logger().info(
                f'waiting for {wanted} subscribers to start the gait', throttle_duration_sec=5.0
            )
            return
        gait_id = self.schedule.start(self.pending_start)
        self.pending_start = None
        self.get_logger().info(f'started {gait_id}')

    def on_timer(self) -> None:
        if self.pending_start is not None:
            self.start_when_subscribed()
        now = self.get_clock().now()
        point = self.schedule.step(now.nanoseconds * 1e-9)
        msg = JointSetpoints(
            name=list(self.robot.joint_names),
            position=point.position.tolist(),
            velocity=point.velocity.tolist(),
            phase=point.phase,
            cycle=point.cycle,
            gait_id=point.gait_id,
            state=int(point.state),
        )
        msg.header.stamp = now.to_msg()
        self.pub.publish(msg)
        self.published += 1

    def on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changed = {p.name: p.value for p in params if p.name in GAIT_KEYS}
        if not changed:
            return SetParametersResult(successful=True)
        if not self.values['allow_external_commands']:
            self.refused_commands += 1
            return SetParametersResult(successful=False, reason=REFUSED)
        values = {**self.values, **changed}
        try:
            if set(changed) == {'frequency'}:
                self.schedule.set_frequency(values['frequency'])
            else:
                gait_id = self.schedule.start(spec_from_values(values))
                self.pending_start = None  # an explicit gait replaces the autostart one
                self.get_logger().info(f'parameters changed: {gait_id} follows')
        except GaitRefused as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.values = values
        return SetParametersResult(successful=True)

    def on_set_gait(self, request: SetGait.Request, response: SetGait.Response):
        command = request.command
        if not self.values['allow_external_commands']:
            self.refused_commands += 1
            response.accepted = False
            response.message = REFUSED
            self.get_logger().warning(f'set_gait: {REFUSED}')
            return response
        try:
            if command == SetGait.Request.COMMAND_SET:
                response.gait_id = self.schedule.start(spec_from_msg(request.gait))
                self.pending_start = None
                response.message = f'{response.gait_id} accepted'
            elif command == SetGait.Request.COMMAND_STOP:
                self.schedule.stop()
                response.message = 'ramping out to the neutral shape'
            elif command in (SetGait.Request.COMMAND_PAUSE, SetGait.Request.COMMAND_RESUME):
                self.schedule.pause(command == SetGait.Request.COMMAND_PAUSE)
                response.message = (
                    'paused' if command == SetGait.Request.COMMAND_PAUSE else ('resumed')
                )
            else:
                raise GaitRefused(f'unknown command {command}')
            response.accepted = True
        except GaitRefused as error:
            response.accepted = False
            response.message = str(error)
        self.get_logger().info(f'set_gait: {response.message}')
        return response

    def shutdown(self) -> None:
        refused = f', refused {self.refused_commands} commands' if self.refused_commands else ''
        print(
            f'gait_generator: published {self.published} messages on {self.pub.topic_name}'
            + refused,
            flush=True,
        )


def main() -> None:
    exit_now(run(GaitGenerator, 'gait_generator', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
