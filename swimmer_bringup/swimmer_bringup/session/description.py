"""The session description: one YAML that both the session runner and pool.launch.py read.

A session names the robot (geometry, servo calibration, mocap mapping), the hardware (`sim`
or `real`), the gait, per-node parameters and the recording options. From it come the
nodes to start, in order, each with its full parameter set. Pure Python, no ROS.
"""

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from swimmer_bringup.bringup.settings import PreflightSettings, parse_preflight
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
    preflight: PreflightSettings = PreflightSettings()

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
        preflight_file: Path | None = None,
    ) -> list[NodeSpec]:
        """Every node to start, in start order, with its complete parameters (the recorder
        stores `preflight_file`, the preflight's results, when given)."""
        derived = {
            'gait_generator': {
                'robot_config': str(self.robot),
                'autostart': True,
                'autostart_subscribers': len(set(SETPOINT_SUBSCRIBERS) & set(self.enabled_nodes)),
                **_gait_parameters(self.gait),
            },
            'servo_driver': {'port': endpoints.serial_port, 'calibration': str(self.servos)},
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
                **_recording_parameters(self.recording, recording_path),
                **({'preflight_file': str(preflight_file)} if preflight_file else {}),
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
    try:
        preflight = parse_preflight(data.get('preflight'), f'{path}: session.preflight')
    except ValueError as error:
        raise SessionError(str(error)) from None
    return Session(
        path=path,
        name=str(data.get('name', path.stem)),
        preflight=preflight,
        hardware=hardware,
        gait=gait,
        nodes={k: dict(v or {}) for k, v in nodes.items()},
        recording=dict(data.get('recording') or {}),
        text=text,
        **files,
    )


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


def launch_plan(path: str | Path, overrides: list[str] | None = None) -> LaunchPlan:
    """The launch file's view of a session: fixed loopback endpoints for the simulation."""
    session = load(path, overrides)
    if not session.simulated:
        return LaunchPlan([], session.node_specs(session.real_endpoints()))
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
    return LaunchPlan(command, session.node_specs(endpoints))
