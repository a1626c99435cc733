"""The session file's schema, composed of one model per section.

    session:
      name, robot, servos, mocap      # the robot's three files, relative to the session file
      hardware: HardwareSection       # kind sim (+ sim: SimConfig) or real (+ endpoints)
      gait: GaitConfig                # swimmer_model.config.gait: the rules set_gait shares
      nodes: NodesSection             # per-node parameters, each node's own schema
      recording: RecordingSection
      ros: RosSection                 # domain id, namespace, external commands
      foxglove: FoxgloveSection       # the live viewer's WebSocket
      steering: SteeringSection       # the steering node and its goal (off by default)
      preflight: PreflightSettings    # swimmer_bringup.session.preflight_settings: the rig checks

A new section is a `Strict` model (swimmer_model.config.schema) in its own module and one
field of `SessionSection`; its defaults make older session files stay valid. Rules that
need the robot's other files (limits, rates, joint names, channels) run when the validation
context carries `facts` (a `SessionFacts`), in the session loader's second pass. Pure.
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from typing import Annotated, Any, Literal

from pydantic import Field, ValidationInfo, model_validator

from swimmer_bringup.recording.parameters import RecorderParams
from swimmer_bringup.session.preflight_settings import PreflightSettings
from swimmer_driver.mocap.mapping import MocapMapping
from swimmer_driver.mocap.parameters import MocapBridgeParams
from swimmer_driver.servo.calibration import Calibration
from swimmer_driver.servo.parameters import ServoDriverParams
from swimmer_driver.sim.schema import SimConfig
from swimmer_model.config.gait import MIN_SETPOINTS_PER_CYCLE, GaitConfig
from swimmer_model.config.gait_limits import steering_offset
from swimmer_model.config.parameters import GaitGeneratorParams, ModelParams, SteeringParams
from swimmer_model.config.robot import RobotConfig
from swimmer_model.config.schema import ConfigError, Strict, declared, refuse
from swimmer_model.control.goals import parse_goal
from swimmer_model.control.steering_controller import Pool
from swimmer_model.gaits.values import GaitRefused

HARDWARE_KINDS = ('sim', 'real')
NATNET_COMMAND_PORT = 1510
NATNET_DATA_PORT = 1511
MAX_DOMAIN_ID = 101
ROS_TOKEN = r'[A-Za-z_][A-Za-z0-9_]*'
ROS_NAMESPACE = re.compile(rf'/?{ROS_TOKEN}(?:/{ROS_TOKEN})*')  # rmw_validate_namespace's rules
MAX_NAMESPACE_LENGTH = 245  # rmw's RMW_NAMESPACE_MAX_LENGTH, with the leading '/'
MIN_WATCHDOG_SETPOINTS = 3  # the watchdog must outlast this many setpoint periods
STEERING_KEYS = {  # steering_offset's refusals by the session key to change
    'family': 'gait.family',
    'amplitude': 'gait.amplitude',
    'approach_amplitude': 'nodes.steering.approach_amplitude',
    'frequency': 'gait.frequency',
}
REAL_KEYS = (
    'serial_port',
    'natnet_server',
    'natnet_local',
    'natnet_multicast',
    'natnet_command_port',
    'natnet_data_port',
)


class HardwareSection(Strict):
    """hardware: `sim` (the simulated pool, settings under sim:) or `real` (its endpoints)."""

    kind: Literal[HARDWARE_KINDS]
    sim: SimConfig | None = None
    serial_port: str = Field('', description="the MULTI module's serial port (pyserial URL)")
    natnet_server: str = Field('', description='the Motive PC (host name or address)')
    natnet_local: str = Field('0.0.0.0', description='interface to receive on')
    natnet_multicast: str = Field('', description="multicast group, '' for unicast")
    natnet_command_port: int = declared(
        NATNET_COMMAND_PORT, '', 'NatNet command port', ge=1, le=65535
    )
    natnet_data_port: int = declared(NATNET_DATA_PORT, '', 'NatNet data port', ge=1, le=65535)

    @model_validator(mode='after')
    def _for_kind(self) -> HardwareSection:
        if self.kind == 'sim':
            stray = [key for key in REAL_KEYS if key in self.model_fields_set]
            if stray:
                raise refuse(stray[0], 'is for real hardware; this session is simulated', 'sim:')
        else:
            if self.sim is not None:
                raise refuse(
                    'sim', 'is for simulated hardware; this session is real', 'leave it out'
                )
            for key in ('serial_port', 'natnet_server'):
                if not getattr(self, key):
                    raise refuse(key, 'missing for real hardware', 'a non-empty string')
        return self


POLICY = 'session.ros.allow_external_commands'  # who may command the robot: set there only
RUN_ID = f'the run id (the external-command policy is {POLICY})'
RUN_KEY = f'the command key made for each run (the external-command policy is {POLICY})'
DERIVED = {  # node parameters the session sets itself, and from what
    'gait_generator': {
        'source': RUN_ID,
        'allow_external_commands': POLICY,
        'command_key_file': RUN_KEY,
        'robot_config': 'session.robot',
        'autostart': 'the session',
        'autostart_subscribers': 'the nodes started',
        'lower': 'the robot and servo files',
        'upper': 'the robot and servo files',
        'max_rate': 'the robot and servo files',
        'servo_bandwidth': 'session.servos',
    },
    'servo_driver': {
        'port': 'session.hardware',
        'calibration': 'session.servos',
        'gait_source': RUN_ID,
        'allow_external_commands': POLICY,
        'command_key_file': RUN_KEY,
    },
    'mocap_bridge': {
        'mocap_config': 'session.mocap',
        'robot_config': 'session.robot',
        'server_address': 'session.hardware',
        'command_port': 'session.hardware',
        'data_port': 'session.hardware',
        'multicast_address': 'session.hardware',
        'local_address': 'session.hardware',
    },
    'model': {'robot_config': 'session.robot'},
    'steering': {
        'robot_config': 'session.robot',
        'goal': 'session.steering.goal',
        'pool_length': "session.mocap's pool",
        'pool_width': "session.mocap's pool",
        'lower': 'the robot and servo files',
        'upper': 'the robot and servo files',
        'max_rate': 'the robot and servo files',
        'allow_external_commands': POLICY,
        'command_key_file': RUN_KEY,
    },
    'recorder': {
        'session_file': 'the session',
        'robot_config': 'session.robot',
        'preflight_file': 'the preflight (--preflight, preflight.run_first)',
        'output': 'the run directory',
        'topics': 'session.recording.topics',
        'split_size_mb': 'session.recording.split_size_mb',
    },
}


class NodesSection(Strict):
    """nodes: parameters per node, on top of those the session derives."""

    gait_generator: GaitGeneratorParams = Field(default_factory=GaitGeneratorParams)
    model: ModelParams = Field(default_factory=ModelParams)
    mocap_bridge: MocapBridgeParams = Field(default_factory=MocapBridgeParams)
    servo_driver: ServoDriverParams = Field(default_factory=ServoDriverParams)
    recorder: RecorderParams = Field(default_factory=RecorderParams)
    steering: SteeringParams = Field(default_factory=SteeringParams)

    @model_validator(mode='after')
    def _not_derived(self) -> NodesSection:
        for node, keys in DERIVED.items():
            for key in sorted(getattr(self, node).model_fields_set & set(keys)):
                raise refuse(
                    f'{node}.{key}', f'is set by the session from {keys[key]}', 'leave it out'
                )
        return self


class RecordingSection(Strict):
    """recording: whether, where and what the recorder writes."""

    enabled: bool = True
    directory: str = Field('runs', min_length=1, description='relative to the working directory')
    topics: list[str] = Field([], description='topics to record, [] = every topic')
    split_size_mb: float = declared(0.0, 'MB', 'start a new part after this many MB', ge=0.0)


class RosSection(Strict):
    """ros: where on the ROS graph the session runs."""

    domain_id: Annotated[int, Field(ge=0, le=MAX_DOMAIN_ID)] | Literal['auto'] = Field(
        'auto', description="ROS_DOMAIN_ID, 'auto': the environment's"
    )
    namespace: str | None = Field(None, description='node namespace, null = from the robot name')
    allow_external_commands: bool = Field(
        False, description='accept set_gait and arm from outside the session'
    )

    @model_validator(mode='after')
    def _ros_namespace(self) -> RosSection:
        name = self.namespace
        if name is not None and not (
            ROS_NAMESPACE.fullmatch(name) and len(name.lstrip('/')) < MAX_NAMESPACE_LENGTH
        ):
            raise refuse(
                'namespace',
                f'{name!r} is not a ROS namespace',
                "names of letters, digits and '_' (not starting with a digit) joined by '/', "
                f"an optional leading '/', no trailing '/', under {MAX_NAMESPACE_LENGTH} "
                'characters, e.g. swimmer or lab/swimmer_2',
            )
        return self


class FoxgloveSection(Strict):
    """foxglove: the live viewer's WebSocket server."""

    enabled: bool = False
    port: int = declared(0, '', 'TCP port, 0 = any free port', ge=0, le=65535)


class SteeringSection(Strict):
    """steering: the steering node (swimmer_model.nodes.steering) and its goal."""

    enabled: bool = Field(False, description='run the steering node with the gait')
    goal: dict[str, Any] = Field(
        default_factory=dict,
        description='the goal (swimmer_model.control.goals), e.g. {mode: waypoints, points: '
        '[[2.2, 0.8]], return_to_start: true}; {} = hold the heading the gait starts with',
    )


@dataclass(frozen=True)
class SessionFacts:
    """The other files' facts the cross-file rules need: the robot (with the limits in force),
    the servo calibration and the mocap mapping."""

    robot: RobotConfig
    calibration: Calibration
    mocap: MocapMapping


class SessionSection(Strict):
    """session: one pool session."""

    name: str = Field(min_length=1)
    robot: str = Field(min_length=1, description='robot YAML, relative to the session file')
    servos: str = Field(min_length=1, description='servo YAML, relative to the session file')
    mocap: str = Field(min_length=1, description='mocap YAML, relative to the session file')
    hardware: HardwareSection
    gait: GaitConfig
    nodes: NodesSection = Field(default_factory=NodesSection)
    recording: RecordingSection = Field(default_factory=RecordingSection)
    ros: RosSection = Field(default_factory=RosSection)
    foxglove: FoxgloveSection = Field(default_factory=FoxgloveSection)
    steering: SteeringSection = Field(default_factory=SteeringSection)
    preflight: PreflightSettings = Field(default_factory=PreflightSettings)

    @model_validator(mode='after')
    def _across_files(self, info: ValidationInfo) -> SessionSection:
        facts: SessionFacts | None = (info.context or {}).get('facts')
        if facts is None:
            return self
        robot, calibration = facts.robot, facts.calibration
        if calibration.names != robot.joint_names:
            raise refuse(
                'servos',
                f'servo joints {list(calibration.names)} differ from the robot joints '
                f'{list(robot.joint_names)}',
                'the same joint names in the same order',
            )
        driver = self.nodes.servo_driver
        highest = max(j.channel for j in calibration.joints)
        if highest >= driver.dsm_channels:
            raise refuse(
                'nodes.servo_driver.dsm_channels',
                f'{driver.dsm_channels} channels, but the servos use channel {highest}',
                f'>= {highest + 1}',
            )
        frames = 1.0 / driver.frame_period
        if self.gait.frequency > frames / MIN_SETPOINTS_PER_CYCLE:
            raise refuse(
                'gait.frequency',
                f'{self.gait.frequency:g} Hz leaves {frames / self.gait.frequency:.1f} servo '
                f'frames per cycle (aliasing)',
                f'<= {frames / MIN_SETPOINTS_PER_CYCLE:g} Hz, the frame rate / '
                f'{MIN_SETPOINTS_PER_CYCLE}',
            )
        setpoint_period = 1.0 / self.nodes.gait_generator.rate
        if driver.watchdog_timeout < MIN_WATCHDOG_SETPOINTS * setpoint_period:
            raise refuse(
                'nodes.servo_driver.watchdog_timeout',
                f'{driver.watchdog_timeout:g} s is under {MIN_WATCHDOG_SETPOINTS} setpoint '
                f'periods ({setpoint_period:g} s each): the servos would drop to neutral '
                'between setpoints',
                f'>= {MIN_WATCHDOG_SETPOINTS * setpoint_period:g} s',
            )
        if self.steering.enabled:
            self._steerable(facts)
        return self

    def _steerable(self, facts: SessionFacts) -> None:
        """The steering's goal inside the pool, and every modulation it may send within the
        joint and rate limits (else the session is refused before anything starts)."""
        pool = facts.mocap.pool
        margin = self.nodes.steering.wall_margin
        if self.steering.goal:
            try:
                parse_goal(self.steering.goal, 'goal', Pool(pool.length, pool.width, margin))
            except ConfigError as error:
                problem = error.problems[0]
                key = '.'.join(k for k in ('steering.goal', problem.key) if k)
                raise refuse(key, problem.problem, problem.allowed) from None
        gait, robot = self.gait, facts.robot
        if gait.family != 'harmonic_3link':
            raise refuse('steering.enabled', f'steers harmonic_3link gaits, not {gait.family}')
        try:
            steering_offset(
                gait.spec(),
                robot,
                self.nodes.steering.max_offset,
                self.nodes.steering.approach_amplitude,
            )
        except GaitRefused as error:
            raise refuse(STEERING_KEYS[error.key], str(error), error.allowed) from None


class SessionFile(Strict):
    """A session YAML file."""

    session: SessionSection
