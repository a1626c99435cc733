"""The session description: one YAML that both the session runner and pool.launch.py read.

A session names the robot (geometry, servo calibration, mocap mapping), the hardware (`sim`
or `real`), the gait, per-node parameters, the recording options and its ROS graph (`ros`:
domain id, namespace, whether outside commands are taken). From it come the nodes to start,
in order, each with its full parameter set. Pure Python, no ROS.
"""

from __future__ import annotations

import json
import os
import re
import sys
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import yaml

from swimmer_bringup.session.preflight_settings import PreflightSettings
from swimmer_bringup.session.schema import (
    NATNET_COMMAND_PORT,
    NATNET_DATA_PORT,
    SessionFacts,
    SessionFile,
    SessionSection,
)
from swimmer_driver.mocap.mapping import load_mocap
from swimmer_driver.servo.calibration import Calibration, load_calibration
from swimmer_driver.sim.configuration import write_sim_config
from swimmer_driver.sim.schema import SimConfig, SimHardwareSection
from swimmer_model.config.gait import GaitContext
from swimmer_model.config.robot import RobotConfig, load_robot, tighter_limits
from swimmer_model.config.schema import ConfigError, Loc, Problem, line_of, validate
from swimmer_model.config.yaml_file import apply_overrides, read_yaml
from swimmer_model.trust.command_key import create_key

# Start order: the recorder (and the live view) first so they are listening before anything
# publishes; then the consumers, the driver, and the gait last. Stopping runs STOP_ORDER.
START_ORDER = (
    'recorder',
    'foxglove_bridge',
    'frames',
    'model',
    'mocap_bridge',
    'servo_driver',
    'steering',
    'gait_generator',
)
STOP_ORDER = (  # the viewers stop with the recorder, after the last state they draw
    'steering',
    'gait_generator',
    'servo_driver',
    'mocap_bridge',
    'model',
    'recorder',
    'frames',
    'foxglove_bridge',
)
SETPOINT_SUBSCRIBERS = ('servo_driver', 'model', 'recorder')  # who must see the first setpoint
PACKAGE_OF = {
    'gait_generator': 'swimmer_model',
    'model': 'swimmer_model',
    'steering': 'swimmer_model',
    'servo_driver': 'swimmer_driver',
    'mocap_bridge': 'swimmer_driver',
    'recorder': 'swimmer_bringup',
    'foxglove_bridge': 'swimmer_bringup',
    'frames': 'swimmer_bringup',
}


EXIT_CONFIG = 2  # exit status of every command for a configuration error


class SessionError(ConfigError):
    """A session description that cannot be used: one line per problem, with file and key."""


@dataclass(frozen=True)
class NodeSpec:
    """One node of a session: what `ros2 run PACKAGE EXECUTABLE` starts, with parameters."""

    name: str
    package: str
    executable: str
    parameters: dict[str, Any]


@dataclass(frozen=True)
class Endpoints:
    """Where the hardware is: the servo port URL and the NatNet server."""

    serial_port: str
    natnet_server: str
    natnet_command_port: int = NATNET_COMMAND_PORT
    natnet_data_port: int = NATNET_DATA_PORT
    natnet_multicast: str = ''
    natnet_local: str = '0.0.0.0'


@dataclass(frozen=True)
class Limit:
    """One joint's limits in force and where each comes from (robot, servos or both)."""

    joint: str
    lower: float  # [rad]
    upper: float  # [rad]
    max_rate: float  # [rad/s]
    source: str

    def __str__(self) -> str:
        return (
            f'{self.joint}: [{self.lower:g}, {self.upper:g}] rad, {self.max_rate:g} rad/s '
            f'({self.source})'
        )


@dataclass(frozen=True)
class Session:
    """A loaded, validated session description: the schema's values after overrides, its
    files resolved, and the joint limits in force (the tighter of robot and servos)."""

    path: Path
    config: SessionSection
    robot: Path
    servos: Path
    mocap: Path
    robot_config: RobotConfig
    calibration: Calibration
    limits: tuple[Limit, ...]
    text: str = ''

    @property
    def ros(self) -> dict[str, Any]:
        """session.ros with its defaults: domain_id (0..101, or 'auto': a free one for a
        simulated session, ROS_DOMAIN_ID for a real one), namespace (default the robot's
        name as a ROS name), allow_external_commands."""
        ros = self.config.ros
        return {
            'domain_id': ros.domain_id,
            'namespace': (ros.namespace or ros_name(self.robot_config.name)).strip('/'),
            'allow_external_commands': ros.allow_external_commands,
        }

    @property
    def namespace(self) -> str:
        """The robot's namespace, '/<name>': every node and relative name lives under it."""
        return '/' + self.ros['namespace']

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def preflight(self) -> PreflightSettings:
        return self.config.preflight

    @property
    def hardware(self) -> dict[str, Any]:
        return self.config.hardware.model_dump()

    @property
    def gait(self) -> dict[str, Any]:
        return self.config.gait.model_dump()

    @property
    def nodes(self) -> dict[str, dict[str, Any]]:
        """The node parameters the file sets (the rest are the nodes' defaults)."""
        return {k: v for k, v in self.config.nodes.model_dump(exclude_unset=True).items() if v}

    @property
    def recording(self) -> dict[str, Any]:
        return self.config.recording.model_dump()

    @property
    def simulated(self) -> bool:
        return self.config.hardware.kind == 'sim'

    @property
    def enabled_nodes(self) -> tuple[str, ...]:
        """Nodes in start order; the recorder and the live bridge only when enabled."""
        optional = {
            'recorder': self.config.recording.enabled,
            'foxglove_bridge': self.config.foxglove.enabled,
            'steering': self.config.steering.enabled,
        }
        return tuple(n for n in START_ORDER if optional.get(n, True))

    def gait_duration(self) -> float | None:
        """Seconds from gait start to the end of its ramp-out, None if it runs until stopped."""
        gait = self.config.gait
        if gait.cycles == 0:
            return None
        return (gait.cycles + 2 * gait.ramp_cycles) / gait.frequency

    def real_endpoints(self) -> Endpoints:
        """The real hardware's endpoints as configured (hardware.kind == real)."""
        hw = self.config.hardware
        return Endpoints(
            serial_port=hw.serial_port,
            natnet_server=hw.natnet_server,
            natnet_command_port=hw.natnet_command_port,
            natnet_data_port=hw.natnet_data_port,
            natnet_multicast=hw.natnet_multicast,
            natnet_local=hw.natnet_local,
        )

    @property
    def sim_settings(self) -> SimConfig:
        """hardware.sim with its preset applied (a simulated session)."""
        return self.config.hardware.sim or SimConfig()

    def sim_hardware(
        self, serial_tcp_port: int | None = None, natnet_port: int = 0
    ) -> SimHardwareSection:
        """What the simulated hardware runs with, in its own format (swimmer_driver
        sim/schema.py): the files, hardware.sim, the gait and its ports on 127.0.0.1
        (serial_tcp_port None: a pty; 0: any free port)."""
        return SimHardwareSection(
            robot=str(self.robot),
            servos=str(self.servos),
            mocap=str(self.mocap),
            settings=self.sim_settings,
            gait=self.config.gait,
            serial_tcp_port=serial_tcp_port,
            natnet_port=natnet_port,
        )

    def at(self, path: Path) -> Session:
        """The same session, described by the resolved file at `path` (its effective_yaml)."""
        return replace(self, path=path, text=path.read_text())

    def effective(self) -> dict[str, Any]:
        """The description as run: every value (defaults included) after the overrides, with
        absolute file paths; what every process reads and what the recording keeps."""
        data = self.config.model_dump(mode='json')
        data.update(robot=str(self.robot), servos=str(self.servos), mocap=str(self.mocap))
        data['nodes'] = self.config.nodes.model_dump(mode='json', exclude_unset=True)
        hardware = self.config.hardware
        if self.simulated:
            data['hardware'] = {'kind': 'sim', 'sim': self.sim_settings.model_dump(mode='json')}
        else:
            data['hardware'] = hardware.model_dump(mode='json', exclude={'sim'})
        return {'session': data}

    def effective_yaml(self) -> str:
        return yaml.safe_dump(self.effective(), sort_keys=False)

    def check_report(self) -> str:
        """What --check prints after the effective description: the limits in force and the
        nodes that would start."""
        lines = [
            '# checked: the files, the overrides and the cross-file rules',
            '# joint limits in force:',
        ]
        lines += [f'#   {limit}' for limit in self.limits]
        lines.append(f'# nodes: {", ".join(self.enabled_nodes)}')
        return '\n'.join(lines)

    def _steering_parameters(self, external: bool, key: dict[str, str]) -> dict[str, Any]:
        """The steering node's parameters: its goal as JSON text, the pool's walls from the
        mocap file, the joint limits in force, the command `key` file ({} when the steering
        is off)."""
        if not self.config.steering.enabled:
            return {}
        pool = load_mocap(self.mocap, self.robot_config.swimmer.n_links).pool
        goal = self.config.steering.goal
        return {
            'robot_config': str(self.robot),
            'goal': json.dumps(goal) if goal else '',
            'pool_length': float(pool.length),
            'pool_width': float(pool.width),
            'lower': [limit.lower for limit in self.limits],
            'upper': [limit.upper for limit in self.limits],
            'max_rate': [limit.max_rate for limit in self.limits],
            'allow_external_commands': external,
            **key,
        }

    def node_specs(
        self,
        endpoints: Endpoints,
        recording_path: Path | None = None,
        run_id: str = '',
        preflight_file: Path | None = None,
        command_key: Path | None = None,
    ) -> list[NodeSpec]:
        """Every node to start, in start order, with its complete parameters. With a run id,
        the gait ids carry it and the driver follows only them (one setpoint source); with
        the run's `command_key` file, the gait generator signs its setpoints and the steering
        its modulations, and the driver and the gait generator take only what is signed; the
        recorder stores `preflight_file`, the preflight's results, when given."""
        external = bool(self.ros['allow_external_commands'])
        key = {'command_key_file': str(command_key) if command_key else ''}
        derived = {
            'gait_generator': {
                'robot_config': str(self.robot),
                'autostart': True,
                'autostart_subscribers': len(set(SETPOINT_SUBSCRIBERS) & set(self.enabled_nodes)),
                'lower': [limit.lower for limit in self.limits],
                'upper': [limit.upper for limit in self.limits],
                'max_rate': [limit.max_rate for limit in self.limits],
                'servo_bandwidth': self.calibration.bandwidth,
                'source': run_id,
                'allow_external_commands': external,
                **key,
                **_gait_parameters(self.config),
            },
            'servo_driver': {
                'port': endpoints.serial_port,
                'calibration': str(self.servos),
                'gait_source': run_id,
                'allow_external_commands': external,
                **key,
            },
            'mocap_bridge': {
                'mocap_config': str(self.mocap),
                'robot_config': str(self.robot),
                'server_address': endpoints.natnet_server,
                'command_port': endpoints.natnet_command_port,
                'data_port': endpoints.natnet_data_port,
                'multicast_address': endpoints.natnet_multicast,
                'local_address': endpoints.natnet_local,
            },
            'model': {'robot_config': str(self.robot)},
            'steering': self._steering_parameters(external, key),
            'frames': {'robot_config': str(self.robot), 'mocap_config': str(self.mocap)},
            'foxglove_bridge': {'port': self.config.foxglove.port, 'session_name': self.name},
            'recorder': {
                'session_file': str(self.path),
                'robot_config': str(self.robot),
                'run_id': run_id,
                'servo_config': str(self.servos),
                'mocap_config': str(self.mocap),
                **_recording_parameters(self.config, recording_path),
                **({'preflight_file': str(preflight_file)} if preflight_file else {}),
            },
        }
        return [
            NodeSpec(
                name,
                PACKAGE_OF[name],
                name,
                {**derived[name], **self.nodes.get(name, {})},
            )
            for name in self.enabled_nodes
        ]


def load(path: str | Path, overrides: list[str] | None = None) -> Session:
    """Read, override (``key.sub=value`` items, values parsed as YAML) and check a session
    and its robot, servo and mocap files; SessionError with one line per problem."""
    try:
        return _load(Path(path).resolve(), overrides or [])
    except ConfigError as error:
        raise SessionError(error.problems) from None


def _load(path: Path, overrides: list[str]) -> Session:
    document, lines, text = read_yaml(path, 'a session YAML file')
    sources = apply_overrides(document, ('session',), overrides)
    source = str(path)
    first = validate(SessionFile, document, source, lines, sources).session
    files = {
        key: (path.parent / getattr(first, key)).resolve() for key in ('robot', 'servos', 'mocap')
    }
    robot = _sub_file(load_robot, files, 'robot', path, lines)
    calibration = _sub_file(load_calibration, files, 'servos', path, lines)
    mocap = _sub_file(lambda p: load_mocap(p, robot.swimmer.n_links), files, 'mocap', path, lines)
    # The servos narrow the robot's limits, and hardware.sim.rig is checked against them,
    # only once they name the robot's joints (a mismatch is refused by SessionSection,
    # naming session.servos)
    wired = calibration if calibration.names == robot.joint_names else None
    limited = robot
    if wired is not None:
        limited = tighter_limits(robot, wired.lower, wired.upper, wired.max_rate)
    facts = SessionFacts(limited, calibration, mocap)
    context = GaitContext(limited, first.nodes.gait_generator.rate, calibration.bandwidth)
    rules = {'gait': context, 'facts': facts, 'calibration': wired}
    config = validate(SessionFile, document, source, lines, sources, rules).session
    return Session(
        path=path,
        config=config,
        robot_config=limited,
        calibration=calibration,
        limits=_limits(robot, limited, calibration),
        text=text,
        **files,
    )


def _sub_file(loader, files: dict[str, Path], key: str, path: Path, lines: dict[Loc, int]):
    """loader(files[key]); a file that cannot be read is the session key's problem."""
    try:
        return loader(files[key])
    except ConfigError as error:
        unreadable = [p for p in error.problems if p.problem.startswith('cannot read')]
        if not unreadable:
            raise
        problem = unreadable[0]
        raise ConfigError(
            [
                Problem(
                    str(path),
                    line_of(lines, ('session', key)),
                    f'session.{key}',
                    f'{files[key]}: {problem.problem}',
                    problem.allowed,
                )
            ]
        ) from None


def _limits(
    robot: RobotConfig, limited: RobotConfig, calibration: Calibration
) -> tuple[Limit, ...]:
    """Per joint: the limits in force (`limited`, the tighter of the robot's and the
    servos'), and whose they are."""
    limits = []
    for j, servo in enumerate(calibration.joints):
        own = (robot.lower[j], robot.upper[j], robot.max_rate[j])
        theirs = (servo.lower, servo.upper, servo.max_rate)
        chosen = (limited.lower[j], limited.upper[j], limited.max_rate[j])
        if own == theirs:
            source = 'robot and servos agree'
        else:
            parts = [
                f'{name} from the {"servos" if chosen[i] != own[i] else "robot"}'
                for i, name in enumerate(('lower', 'upper', 'max_rate'))
                if own[i] != theirs[i]
            ]
            source = 'robot and servos differ, the tighter in force: ' + ', '.join(parts)
        limits.append(Limit(robot.joint_names[j], *map(float, chosen), source))
    return tuple(limits)


def check_run_folder(
    directory: Path, source: str, key: str = 'session.recording.directory'
) -> None:
    """ConfigError unless a run directory could be created under `directory` (nothing is
    created here)."""
    existing = directory
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        problem = f'{directory}: {existing} is not a directory'
    elif not os.access(existing, os.W_OK | os.X_OK):
        problem = f'{directory}: {existing} is not writable'
    else:
        return
    raise SessionError([Problem(source, None, key, problem, 'a writable directory')])


def prepare(
    path: str | Path, overrides: list[str], runs: Path | None, runs_option: str, check: bool
) -> Session | int:
    """The checked session to run, with its run folder (`runs`, named by `runs_option`, or
    the session's recording.directory) checked; or the exit code: EXIT_CONFIG when refused
    (the problems printed, one line each), 0 when only checking (the effective description
    printed)."""
    try:
        session = load(path, overrides)
        if runs is None:
            check_run_folder(Path(session.config.recording.directory), str(session.path))
        else:
            check_run_folder(runs, runs_option)
    except SessionError as error:
        print(error, file=sys.stderr)
        return EXIT_CONFIG
    if check:
        print(session.effective_yaml() + session.check_report())
        return 0
    return session


def _gait_parameters(config: SessionSection) -> dict[str, Any]:
    """The gait as gait_generator parameters (per-joint lists only when set)."""
    gait = config.gait.model_dump()
    return {k: v for k, v in gait.items() if not isinstance(v, list) or v}


def _recording_parameters(config: SessionSection, path: Path | None) -> dict[str, Any]:
    recording = config.recording
    params: dict[str, Any] = {}
    if path is not None:
        params['output'] = str(path)
    if recording.topics:
        params['topics'] = list(recording.topics)
    if recording.split_size_mb:
        params['split_size_mb'] = recording.split_size_mb
    return params


SIM_SERIAL_TCP_PORT = 5761  # loopback TCP port of the simulated transmitter under launch
SIM_NATNET_PORT = 1510  # loopback NatNet command port of the simulated pool under launch
SIM_FILE = 'sim_hardware.yaml'  # the simulated hardware's resolved file
COMMAND_KEY_FILE = 'command.key'  # a run's command key (owner-only), in its folder


@dataclass(frozen=True)
class LaunchPlan:
    """What pool.launch.py starts: the simulated hardware's arguments (if sim) and the nodes."""

    hardware_command: list[str]
    nodes: list[NodeSpec]
    namespace: str = '/'  # every node runs under it (ROS_DOMAIN_ID is the launcher's)


def launch_plan(
    path: str | Path, overrides: list[str] | None = None, directory: Path | None = None
) -> LaunchPlan:
    """The launch file's view of a session: fixed loopback endpoints for the simulation,
    whose resolved file is written into `directory` (default: a new temporary one), with a
    new command key there (COMMAND_KEY_FILE) that the nodes sign and check commands with."""
    session = load(path, overrides)
    directory = directory or Path(tempfile.mkdtemp(prefix='swimmer-launch-'))
    key = create_key(directory / COMMAND_KEY_FILE)
    if not session.simulated:
        nodes = session.node_specs(session.real_endpoints(), command_key=key)
        return LaunchPlan([], nodes, session.namespace)
    endpoints = Endpoints(
        serial_port=f'socket://127.0.0.1:{SIM_SERIAL_TCP_PORT}',
        natnet_server='127.0.0.1',
        natnet_command_port=SIM_NATNET_PORT,
        natnet_local='127.0.0.1',
    )
    config = write_sim_config(
        session.sim_hardware(SIM_SERIAL_TCP_PORT, SIM_NATNET_PORT), directory / SIM_FILE
    )
    nodes = session.node_specs(endpoints, command_key=key)
    return LaunchPlan(['--config', str(config)], nodes, session.namespace)


def ros_name(text: str) -> str:
    """`text` as one ROS name token: 'Three-link #2' -> 'three_link_2'."""
    token = '_'.join(re.findall(r'[a-z0-9]+', text.lower()))
    return f'r{token}' if token[:1].isdigit() else token
