"""gait_generator node: publishes the active gait's joint setpoints on joint_setpoints.

Gaits come from parameters (started at launch with autostart) or from the set_gait service
(names relative to the node's namespace). Frequency changes apply live with a continuous
phase; any other gait parameter starts the new gait after the current one ramps out. In a
session that does not allow external commands (allow_external_commands false), set_gait
requests and gait parameter changes from outside are refused. A running 3-link harmonic gait
takes per-cycle modulations on gait_modulation (the steering node's): applied at their
cycle's start and blended over it, or refused with one line and counted (a past cycle,
another gait, not finite, beyond the limits). With lag_compensation it measures the servos'
response each whole running cycle (the state's raw joint angles against its own commands)
and leads the commands to cancel it (gaits.lead), the estimate kept in servo_lag_file for
the next session; a lead beyond the limits is refused in one line. Follows ROS time, so it
runs under use_sim_time.
"""

import math
from pathlib import Path

import numpy as np
from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter
from swimmer_msgs.msg import Gait, GaitModulation, JointSetpoints, SwimmerState
from swimmer_msgs.srv import SetGait

from swimmer_model.config.gait import (
    PER_JOINT,
    GaitConfig,
    GaitContext,
    check_gait,
    joint_limits,
    refusal,
)
from swimmer_model.config.parameters import GaitGeneratorParams
from swimmer_model.config.robot import load_robot
from swimmer_model.config.schema import ConfigError, Problem
from swimmer_model.config.servo_lag import ServoLag, load_servo_lag, save_servo_lag
from swimmer_model.control.lag import CycleResponses
from swimmer_model.gaits.families import GAIT_FAMILIES
from swimmer_model.gaits.schedule import (
    GaitRefused,
    GaitSchedule,
    GaitSpec,
    GaitState,
    Lead,
    Modulation,
)
from swimmer_model.physics.se2 import wrap
from swimmer_model.ros import names
from swimmer_model.ros.fast_exit import exit_now
from swimmer_model.ros.node_main import NodeStartError, run
from swimmer_model.ros.params import declare, param_specs
from swimmer_model.ros.qos import DATA_QOS, SUBSCRIBER_QOS

PARAMS = param_specs(GaitGeneratorParams) + param_specs(GaitConfig, {'family': GAIT_FAMILIES[0]})
GAIT_KEYS = tuple(GaitConfig.model_fields)
TOPIC = names.JOINT_SETPOINTS
PREFIX = {'set_gait': ('gait',), 'parameters': ()}  # key paths of the errors: gait.frequency
REFUSED = 'refused: this session does not take gait commands from outside'


def gait_from_values(values: dict) -> dict:
    """The gait parameters as a gait mapping (the per-joint lists only for the harmonic family:
    otherwise they hold ROS's placeholder)."""
    gait = {key: values[key] for key in GAIT_KEYS}
    for key in PER_JOINT:
        gait[key] = [float(v) for v in gait[key]]  # ROS gives array('d')
        if gait['family'] != 'harmonic':
            gait.pop(key)
    return gait


def gait_from_msg(gait: Gait) -> dict:
    """A swimmer_msgs/Gait as a gait mapping (family by name; an unknown index stays a
    number, which the schema refuses; empty per-joint lists left out)."""
    data = {
        'family': GAIT_FAMILIES[gait.family] if gait.family < len(GAIT_FAMILIES) else gait.family,
        'amplitude': gait.amplitude,
        'frequency': gait.frequency,
        'phase': gait.phase,
        'offset': gait.offset,
        'ramp_cycles': gait.ramp_cycles,
        'cycles': gait.cycles,
    }
    for key in PER_JOINT:
        if len(getattr(gait, key)):
            data[key] = [float(v) for v in getattr(gait, key)]
    return data


def gait_msg(spec: GaitSpec | None) -> Gait:
    """The swimmer_msgs/Gait of a GaitSpec (an all-zero one for None: idle)."""
    if spec is None:
        return Gait()
    return Gait(
        family=GAIT_FAMILIES.index(spec.family),
        amplitude=float(spec.amplitude),
        frequency=float(spec.frequency),
        phase=float(spec.phase),
        offset=float(spec.offset),
        amplitudes=[float(v) for v in spec.amplitudes],
        phases=[float(v) for v in spec.phases],
        offsets=[float(v) for v in spec.offsets],
        ramp_cycles=int(spec.ramp_cycles),
        cycles=int(spec.cycles),
    )


class GaitGenerator(Node):
    """Steps a GaitSchedule on a timer and publishes JointSetpoints."""

    def __init__(self) -> None:
        super().__init__('gait_generator')
        self.values = declare(self, PARAMS)
        try:
            robot = load_robot(self.values['robot_config'])
        except ConfigError as error:
            raise NodeStartError(error) from None
        limits = {}
        for key in ('lower', 'upper', 'max_rate'):
            given = [float(v) for v in self.values[key]]
            limits[key] = [] if given == [0.0] else given  # ROS's placeholder for "none"
            if limits[key] and len(given) != robot.swimmer.n_joints:
                raise NodeStartError(
                    f'{key}: {len(given)} values for {robot.swimmer.n_joints} joints'
                )
        self.robot = joint_limits(robot, **limits)
        bandwidth = self.values['servo_bandwidth'] or None
        self.gait_context = GaitContext(self.robot, self.values['rate'], bandwidth)
        self.schedule = GaitSchedule(self.robot, source=self.values['source'])
        self.refused_commands = 0
        self.modulations = 0
        self.refused_modulations = 0
        self.published = 0
        self._last_gait_id = ''
        self.pub = self.create_publisher(JointSetpoints, TOPIC, DATA_QOS)
        self.create_subscription(
            GaitModulation, names.GAIT_MODULATION, self.on_modulation, SUBSCRIBER_QOS
        )
        self.create_service(SetGait, names.SET_GAIT, self.on_set_gait)
        self.add_on_set_parameters_callback(self.on_parameters)
        self.pending_start = None
        self._gait: tuple[GaitSpec | None, Gait] | None = None
        if self.values['autostart']:
            try:
                self.pending_start = self.checked(gait_from_values(self.values), 'parameters')
            except ConfigError as error:
                raise NodeStartError(f'gait refused: {error}') from None
        self.lag: CycleResponses | None = None
        self.lag_refused = 0
        self.lead_frequency = 0.0  # [Hz] of the gait the estimate comes from
        if self.values['lag_compensation']:
            self.lag = CycleResponses()
            self.start_lead()
            self.create_subscription(SwimmerState, names.STATE, self.on_state, SUBSCRIBER_QOS)
        self.create_timer(1.0 / self.values['rate'], self.on_timer)

    # -- servo lag compensation -----------------------------------------------------------
    def start_lead(self) -> None:
        """The lead of this robot's servo lag file, if it has one."""
        path = self.values['servo_lag_file']
        if not path or not Path(path).exists():
            self.get_logger().info('servo lag: no file yet, measured from the first cycles')
            return
        try:
            stored = load_servo_lag(path)
        except ConfigError as error:
            raise NodeStartError(error) from None
        if stored.joints != list(self.robot.joint_names):
            raise NodeStartError(
                f'{path}: servo lag of joints {stored.joints}, not {list(self.robot.joint_names)}'
            )
        self.set_lead(Lead(tuple(stored.lag), tuple(stored.ratio)), f'from {path}')

    def set_lead(self, lead: Lead, source: str) -> None:
        try:
            self.schedule.set_lead(lead)
        except GaitRefused as error:
            self.lag_refused += 1
            self.get_logger().warning(f'servo lag lead refused ({source}): {error}')
            return
        lags = ', '.join(f'{1e3 * v:.1f}' for v in lead.lag)
        ratios = ', '.join(f'{v:.3f}' for v in lead.ratio)
        self.get_logger().info(f'servo lag lead {lags} ms, ratio {ratios} ({source})')

    def on_state(self, msg: SwimmerState) -> None:
        """The raw joint angles (not smoothed: smoothing would add its own delay)."""
        yaws = [link.yaw if link.valid else math.nan for link in msg.links_raw]
        if len(yaws) == self.robot.swimmer.n_links:
            t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
            latency = msg.latency if math.isfinite(msg.latency) and msg.latency > 0 else 0.0
            self.lag.measure(t - latency, wrap(np.diff(yaws)))  # the exposure's time

    def checked(self, gait: dict, source: str) -> GaitSpec:
        """The gait checked by the session file's rules (swimmer_model.config.gait)."""
        return check_gait(gait, self.gait_context, source, prefix=PREFIX[source])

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
            gait=self.gait_of(point.spec),
        )
        msg.header.stamp = now.to_msg()
        self.pub.publish(msg)
        self.published += 1
        if self.lag is not None and point.spec is not None:
            estimate = self.lag.command(
                now.nanoseconds * 1e-9,
                point.position,
                point.gait_id,
                point.cycle,
                point.state == GaitState.RUNNING,
                point.spec.frequency,
            )
            if estimate is not None:
                self.lead_frequency = point.spec.frequency
                self.set_lead(
                    Lead(tuple(estimate.lag.tolist()), tuple(estimate.ratio.tolist())),
                    f'{self.lag.estimator.windows} cycles measured',
                )
        if point.gait_id != self._last_gait_id:
            if self._last_gait_id and not point.gait_id:
                self.get_logger().info(f'ended {self._last_gait_id}')
            self._last_gait_id = point.gait_id

    def on_modulation(self, msg: GaitModulation) -> None:
        """A per-cycle modulation of the running gait: applied, or refused in one line."""
        modulation = Modulation(
            msg.gait_id, int(msg.cycle), msg.amplitude, msg.phase, msg.offset, bool(msg.stop)
        )
        try:
            spec = self.schedule.modulate(modulation)
        except GaitRefused as error:
            self.refused_modulations += 1
            self.get_logger().warning(
                f'modulation refused ({self.refused_modulations} so far): {error}'
                + (f'; allowed: {error.allowed}' if error.allowed else '')
            )
            return
        self.modulations += 1
        what = (
            'ramping out'
            if modulation.stop
            else f'amplitude {spec.amplitude:.3f}, phase {spec.phase:.3f}, '
            f'offset {spec.offset:.3f} rad'
        )
        self.get_logger().debug(f'cycle {modulation.cycle} of {modulation.gait_id}: {what}')
        if modulation.stop:
            self.get_logger().info(f'stop from cycle {modulation.cycle} of {modulation.gait_id}')

    def gait_of(self, spec: GaitSpec | None) -> Gait:
        """The Gait message of spec, built once per gait (and frequency)."""
        if self._gait is None or self._gait[0] != spec:
            self._gait = (spec, gait_msg(spec))
        return self._gait[1]

    def on_parameters(self, params: list[Parameter]) -> SetParametersResult:
        changed = {p.name: p.value for p in params if p.name in GAIT_KEYS}
        if not changed:
            return SetParametersResult(successful=True)
        if not self.values['allow_external_commands']:
            self.refused_commands += 1
            return SetParametersResult(successful=False, reason=REFUSED)
        values = {**self.values, **changed}
        try:
            spec = self.checked(gait_from_values(values), 'parameters')
            if set(changed) == {'frequency'}:
                self.schedule.set_frequency(spec.frequency)
            else:
                gait_id = self.schedule.start(spec)
                self.pending_start = None  # an explicit gait replaces the autostart one
                self.get_logger().info(f'parameters changed: {gait_id} follows')
        except GaitRefused as error:
            reason = str(refusal(error, 'parameters', PREFIX['parameters']))
            return SetParametersResult(successful=False, reason=reason)
        except ConfigError as error:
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
                spec = self.checked(gait_from_msg(request.gait), 'set_gait')
                response.gait_id = self.schedule.start(spec)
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
                problem = f'{command} is not a command'
                allowed = '0 set, 1 stop, 2 pause, 3 resume'
                raise ConfigError([Problem('set_gait', None, 'command', problem, allowed)])
            response.accepted = True
        except GaitRefused as error:
            response.accepted = False
            response.message = str(refusal(error, 'set_gait', PREFIX['set_gait']))
        except ConfigError as error:
            response.accepted = False
            response.message = str(error)
        self.get_logger().info(f'set_gait: {response.message}')
        return response

    def shutdown(self) -> None:
        self.save_servo_lag()
        refused = f', refused {self.refused_commands} commands' if self.refused_commands else ''
        if self.modulations or self.refused_modulations:
            refused += (
                f', applied {self.modulations} modulations, refused {self.refused_modulations}'
            )
        print(
            f'gait_generator: published {self.published} messages on {self.pub.topic_name}'
            + refused,
            flush=True,
        )

    def save_servo_lag(self) -> None:
        """The estimate into the robot's servo lag file, for the next session."""
        path = self.values['servo_lag_file']
        estimator = None if self.lag is None else self.lag.estimator
        if not path or estimator is None or not estimator.windows:
            return
        lag = ServoLag(
            joints=list(self.robot.joint_names),
            lag=estimator.lag.tolist(),
            ratio=estimator.ratio.tolist(),
            frequency=self.lead_frequency,
            windows=estimator.windows,
        )
        try:
            save_servo_lag(path, lag)
        except OSError as error:
            print(f'gait_generator: servo lag not saved to {path}: {error}', flush=True)
            return
        print(
            f'gait_generator: servo lag of {estimator.windows} cycles saved to {path}', flush=True
        )


def main() -> None:
    exit_now(run(GaitGenerator, 'gait_generator', __doc__.splitlines()[0], PARAMS))


if __name__ == '__main__':
    main()
