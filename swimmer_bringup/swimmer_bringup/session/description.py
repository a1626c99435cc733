"""The session description: one YAML that both the session runner and pool.launch.py read.

A session names the robot (geometry, servo calibration, mocap mapping), the hardware (`sim`
or `real`), the gait, per-node parameters, the recording options and its ROS graph (`ros`:
domain id, namespace, whether outside commands are taken). From it come the nodes to start,
in order, each with its full parameter set. Pure Python, no ROS.
"""

import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swimmer_model.config.robot import RobotConfigError, load_robot
from swimmer_model.config.yaml_file import read_section

GAIT_FAMILIES = ('harmonic_3link', 'travelling_wave', 'harmonic')
HARDWARE_KINDS = ('sim', 'real')
DEFAULT_NATNET_COMMAND_PORT = 1510
DEFAULT_NATNET_DATA_PORT = 1511

# Start order: the recorder first so it is listening before anything publishes; then the
# consumers, the driver, and the gait last. Stopping runs the order of STOP_ORDER.
START_ORDER = ('recorder', 'model', 'mocap_bridge', 'servo_driver', 'gait_generator')
STOP_ORDER = ('gait_generator', 'servo_driver', 'mocap_bridge', 'model', 'recorder')
SETPOINT_SUBSCRIBERS = ('servo_driver', 'model', 'recorder')  # who must see the first setpoint
PACKAGE_OF = {
    'gait_generator': 'swimmer_model',
    'model': 'swimmer_model',
    'servo_driver': 'swimmer_driver',
    'mocap_bridge': 'swimmer_driver',
    'recorder': 'swimmer_bringup',
}


class SessionError(ValueError):
    """A session description that cannot be used, with the file and key at fault."""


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
    natnet_command_port: int = DEFAULT_NATNET_COMMAND_PORT
    natnet_data_port: int = DEFAULT_NATNET_DATA_PORT
    natnet_multicast: str = ''
    natnet_local: str = '0.0.0.0'


@dataclass(frozen=True)
class Session:
    """A loaded, validated session description."""

    path: Path
    name: str
    robot: Path
    servos: Path
    mocap: Path
    hardware: dict[str, Any]
    gait: dict[str, Any]
    nodes: dict[str, dict[str, Any]] = field(default_factory=dict)
    recording: dict[str, Any] = field(default_factory=dict)
    text: str = ''
    ros: dict[str, Any] = field(default_factory=dict)  # see _ros_section

    @property
    def namespace(self) -> str:
        """The robot's namespace, '/<name>': every node and relative name lives under it."""
        return '/' + self.ros['namespace']

    @property
    def simulated(self) -> bool:
        return self.hardware['kind'] == 'sim'

    @property
    def enabled_nodes(self) -> tuple[str, ...]:
        """Nodes in start order; the recorder only when recording is enabled."""
        recording = bool(self.recording.get('enabled', True))
        return tuple(n for n in START_ORDER if n != 'recorder' or recording)

    def gait_duration(self) -> float | None:
        """Seconds from gait start to the end of its ramp-out, None if it runs until stopped."""
        cycles = int(self.gait.get('cycles', 0))
        if cycles == 0:
            return None
        ramps = 2 * int(self.gait.get('ramp_cycles', 0))
        return (cycles + ramps) / float(self.gait['frequency'])

    def real_endpoints(self) -> Endpoints:
        """The real hardware's endpoints as configured (hardware.kind == real)."""
        hw = self.hardware
        return Endpoints(
            serial_port=str(_require(hw, 'serial_port', self.path)),
            natnet_server=str(_require(hw, 'natnet_server', self.path)),
            natnet_command_port=int(hw.get('natnet_command_port', DEFAULT_NATNET_COMMAND_PORT)),
            natnet_data_port=int(hw.get('natnet_data_port', DEFAULT_NATNET_DATA_PORT)),
            natnet_multicast=str(hw.get('natnet_multicast', '') or ''),
            natnet_local=str(hw.get('natnet_local', '0.0.0.0')),
        )

    def node_specs(
        self,
        endpoints: Endpoints,
        recording_path: Path | None = None,
        run_id: str = '',
    ) -> list[NodeSpec]:
        """Every node to start, in start order, with its complete parameters. With a run id,
        the gait ids carry it and the driver follows only them (one setpoint source)."""
        external = bool(self.ros['allow_external_commands'])
        derived = {
            'gait_generator': {
                'robot_config': str(self.robot),
                'autostart': True,
                'autostart_subscribers': len(set(SETPOINT_SUBSCRIBERS) & set(self.enabled_nodes)),
                'source': run_id,
                'allow_external_commands': external,
                **_gait_parameters(self.gait),
            },
            'servo_driver': {
                'port': endpoints.serial_port,
                'calibration': str(self.servos),
                'gait_source': run_id,
                'allow_external_commands': external,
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
            'recorder': {
                'session_file': str(self.path),
                'robot_config': str(self.robot),
                'run_id': run_id,
                **_recording_parameters(self.recording, recording_path),
            },
        }
        return [
            NodeSpec(name, PACKAGE_OF[name], name, {**derived[name], **self.nodes.get(name, {})})
            for name in self.enabled_nodes
        ]


def load(path: str | Path, overrides: list[str] | None = None) -> Session:
    """Read, override (``key.sub=value`` items, values parsed as YAML) and validate a session."""
    path = Path(path).resolve()
    data, text = read_section(path, 'session', overrides or [], SessionError)
    return _validate(data, path, text)


def _validate(data: dict, path: Path, text: str) -> Session:
    base = path.parent
    files = {}
    for key in ('robot', 'servos', 'mocap'):
        file = (base / str(_require(data, key, path))).resolve()
        if not file.is_file():
            raise SessionError(f'{path}: session.{key}: {file} does not exist')
        files[key] = file
    hardware = _mapping(data, 'hardware', path)
    if hardware.get('kind') not in HARDWARE_KINDS:
        raise SessionError(f'{path}: session.hardware.kind must be one of {HARDWARE_KINDS}')
    gait = _mapping(data, 'gait', path)
    if gait.get('family') not in GAIT_FAMILIES:
        raise SessionError(f'{path}: session.gait.family must be one of {GAIT_FAMILIES}')
    frequency = gait.get('frequency')
    if not isinstance(frequency, (int, float)) or not frequency > 0:
        raise SessionError(f'{path}: session.gait.frequency must be a positive number [Hz]')
    nodes = data.get('nodes') or {}
    unknown = set(nodes) - set(START_ORDER)
    if unknown:
        raise SessionError(f'{path}: session.nodes: unknown node(s) {sorted(unknown)}')
    ros = _ros_section(data.get('ros') or {}, path, files['robot'], hardware['kind'] == 'sim')
    return Session(
        ros=ros,
        path=path,
        name=str(data.get('name', path.stem)),
        hardware=hardware,
        gait=gait,
        nodes={k: dict(v or {}) for k, v in nodes.items()},
        recording=dict(data.get('recording') or {}),
        text=text,
        **files,
    )


AUTO_DOMAIN = 'auto'
MAX_DOMAIN_ID = 101  # the highest domain id ROS 2 recommends on Linux (ephemeral ports)
ROS_KEYS = ('domain_id', 'namespace', 'allow_external_commands')


def _ros_section(ros: Any, path: Path, robot: Path, simulated: bool) -> dict[str, Any]:
    """session.ros, validated, with its defaults.

    domain_id: 0..101, or 'auto' (simulated sessions only: the runner picks a free one);
    default 'auto' for sim, None for real (the runner then takes ROS_DOMAIN_ID). namespace:
    default the robot's name as a ROS name. allow_external_commands: default false.
    """
    where = f'{path}: session.ros'
    if not isinstance(ros, dict):
        raise SessionError(f'{where} must be a mapping')
    unknown = set(ros) - set(ROS_KEYS)
    if unknown:
        raise SessionError(f'{where}: unknown key(s) {sorted(unknown)}; known: {ROS_KEYS}')
    domain = ros.get('domain_id', AUTO_DOMAIN if simulated else None)
    if domain == AUTO_DOMAIN and not simulated:
        raise SessionError(f'{where}.domain_id: a real session needs a fixed domain id')
    if domain not in (AUTO_DOMAIN, None) and not (
        isinstance(domain, int) and not isinstance(domain, bool) and 0 <= domain <= MAX_DOMAIN_ID
    ):
        raise SessionError(
            f"{where}.domain_id must be 0..{MAX_DOMAIN_ID} or 'auto', not {domain!r}"
        )
    namespace = ros.get('namespace')
    if namespace is None:
        try:
            namespace = ros_name(load_robot(robot).name)
        except RobotConfigError as error:
            raise SessionError(str(error)) from None
    namespace = str(namespace).strip('/')
    if not namespace or ros_name(namespace) != namespace:
        raise SessionError(
            f'{where}.namespace {namespace!r}: letters, digits and _, not starting with a digit'
        )
    external = ros.get('allow_external_commands', False)
    if not isinstance(external, bool):
        raise SessionError(f'{where}.allow_external_commands must be true or false')
    return {'domain_id': domain, 'namespace': namespace, 'allow_external_commands': external}


def ros_name(text: str) -> str:
    """`text` as one ROS name token: 'Three-link #2' -> 'three_link_2'."""
    token = '_'.join(re.findall(r'[a-z0-9]+', text.lower()))
    return f'r{token}' if token[:1].isdigit() else token


def _require(data: dict, key: str, path: Path) -> Any:
    if data.get(key) in (None, ''):
        raise SessionError(f'{path}: missing session key {key!r}')
    return data[key]


def _mapping(data: dict, key: str, path: Path) -> dict:
    value = _require(data, key, path)
    if not isinstance(value, dict):
        raise SessionError(f'{path}: session.{key} must be a mapping')
    return dict(value)


def _gait_parameters(gait: dict) -> dict[str, Any]:
    """The gait as gait_generator parameters (floats where ROS expects doubles)."""
    params: dict[str, Any] = {'family': gait['family']}
    for key in ('amplitude', 'frequency', 'phase', 'offset'):
        if key in gait:
            params[key] = float(gait[key])
    for key in ('amplitudes', 'phases', 'offsets'):
        if gait.get(key):
            params[key] = [float(v) for v in gait[key]]
    for key in ('ramp_cycles', 'cycles'):
        if key in gait:
            params[key] = int(gait[key])
    return params


def _recording_parameters(recording: dict, path: Path | None) -> dict[str, Any]:
    params: dict[str, Any] = {}
    if path is not None:
        params['output'] = str(path)
    if recording.get('topics'):
        params['topics'] = [str(t) for t in recording['topics']]
    if recording.get('split_size_mb'):
        params['split_size_mb'] = float(recording['split_size_mb'])
    return params


SIM_SERIAL_TCP_PORT = 5761  # loopback TCP port of the simulated transmitter under launch
SIM_NATNET_PORT = 1510  # loopback NatNet command port of the simulated pool under launch


@dataclass(frozen=True)
class LaunchPlan:
    """What pool.launch.py starts: the simulated hardware's arguments (if sim) and the nodes."""

    hardware_command: list[str]
    nodes: list[NodeSpec]
    namespace: str = '/'  # every node runs under it (ROS_DOMAIN_ID is the launcher's)


def launch_plan(path: str | Path, overrides: list[str] | None = None) -> LaunchPlan:
    """The launch file's view of a session: fixed loopback endpoints for the simulation."""
    session = load(path, overrides)
    if not session.simulated:
        return LaunchPlan([], session.node_specs(session.real_endpoints()), session.namespace)
    endpoints = Endpoints(
        serial_port=f'socket://127.0.0.1:{SIM_SERIAL_TCP_PORT}',
        natnet_server='127.0.0.1',
        natnet_command_port=SIM_NATNET_PORT,
        natnet_local='127.0.0.1',
    )
    command = [
        '--session',
        str(session.path),
        '--tcp',
        str(SIM_SERIAL_TCP_PORT),
        '--natnet-port',
        str(SIM_NATNET_PORT),
        *[f'--set={o}' for o in overrides or []],
    ]
    return LaunchPlan(command, session.node_specs(endpoints), session.namespace)
