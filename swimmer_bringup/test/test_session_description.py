"""The session description: loading, overrides, validation, and the nodes it starts."""

import stat
from pathlib import Path

import pytest
import yaml

from swimmer_bringup.session.description import (
    COMMAND_KEY_FILE,
    SIM_FILE,
    SIM_NATNET_PORT,
    SIM_SERIAL_TCP_PORT,
    START_ORDER,
    Endpoints,
    SessionError,
    launch_plan,
    load,
)
from swimmer_bringup.session.sim_hardware import resolve_sim_config, sim_setup_of
from swimmer_driver.sim.configuration import load_sim_setup
from swimmer_model.config.robot import load_robot
from swimmer_model.trust.command_key import load_key

CONFIG = Path(__file__).resolve().parents[1] / 'config'
SESSIONS = sorted(CONFIG.glob('session_*.yaml'))
ENDPOINTS = Endpoints(serial_port='/dev/pts/9', natnet_server='127.0.0.1', natnet_command_port=4000)


def test_the_four_shipped_sessions_load():
    names = {path.stem for path in SESSIONS}
    assert names == {
        'session_sim_3link',
        'session_sim_5link',
        'session_real_3link',
        'session_real_5link',
    }
    for path in SESSIONS:
        session = load(path)
        assert session.simulated == ('_sim_' in path.name)
        assert session.robot.is_file() and session.servos.is_file() and session.mocap.is_file()


def test_sim_3link_is_the_papers_run_and_lasts_its_cycles():
    session = load(CONFIG / 'session_sim_3link.yaml')
    assert session.gait['amplitude'] == 0.78 and session.gait['phase'] == 0.25
    # 10 cycles plus one ramp-in and one ramp-out cycle at 0.25 Hz.
    assert session.gait_duration() == pytest.approx(12 / 0.25)


def test_the_runs_command_key_goes_to_the_nodes_that_sign_or_check_commands():
    session = load(CONFIG / 'session_sim_3link.yaml', ['steering.enabled=true'])
    key = Path('/tmp/run/command.key')
    specs = {s.name: s.parameters for s in session.node_specs(ENDPOINTS, command_key=key)}
    signing = {n for n, p in specs.items() if p.get('command_key_file') == str(key)}
    assert signing == {'gait_generator', 'steering', 'servo_driver'}
    unkeyed = {s.name: s.parameters for s in session.node_specs(ENDPOINTS)}
    assert {p.get('command_key_file') for p in unkeyed.values()} == {None, ''}


@pytest.mark.parametrize('name', ['session_sim_3link.yaml', 'session_real_3link.yaml'])
def test_each_launch_makes_its_own_private_command_key_for_its_nodes(tmp_path, name):
    plan = launch_plan(CONFIG / name, directory=tmp_path)
    key = tmp_path / COMMAND_KEY_FILE
    assert stat.S_IMODE(key.stat().st_mode) == 0o600
    given = {s.name: s.parameters.get('command_key_file') for s in plan.nodes}
    assert given['gait_generator'] == given['servo_driver'] == str(key)
    again = tmp_path / 'again'
    again.mkdir()
    launch_plan(CONFIG / name, directory=again)
    assert load_key(again / COMMAND_KEY_FILE) != load_key(key)


def test_node_specs_in_start_order_with_derived_parameters():
    session = load(CONFIG / 'session_sim_3link.yaml')
    specs = session.node_specs(ENDPOINTS, Path('/tmp/x.mcap'))
    # Every node but the live view and the steering, off unless the session turns them on.
    assert [s.name for s in specs] == [
        n for n in START_ORDER if n not in ('foxglove_bridge', 'steering')
    ]
    by_name = {s.name: s for s in specs}
    assert by_name['servo_driver'].parameters['port'] == '/dev/pts/9'
    assert by_name['servo_driver'].parameters['frame_period'] == 0.011
    assert by_name['mocap_bridge'].parameters['command_port'] == 4000
    assert by_name['gait_generator'].parameters['amplitude'] == 0.78
    assert by_name['gait_generator'].parameters['family'] == 'harmonic_3link'
    # Driver, model and recorder must all have matched before the gait starts.
    assert by_name['gait_generator'].parameters['autostart_subscribers'] == 3
    assert by_name['recorder'].parameters['output'] == '/tmp/x.mcap'
    assert by_name['model'].package == 'swimmer_model'
    assert all(
        isinstance(v, (bool, int, float, str, list)) for s in specs for v in s.parameters.values()
    )


def test_the_live_view_is_a_session_option_with_a_port():
    path = CONFIG / 'session_sim_3link.yaml'
    assert 'foxglove_bridge' not in load(path).enabled_nodes
    session = load(path, ['foxglove.enabled=true', 'foxglove.port=0'])
    specs = {s.name: s for s in session.node_specs(ENDPOINTS)}
    bridge = specs['foxglove_bridge']
    assert (bridge.package, bridge.parameters['port']) == ('swimmer_bringup', 0)
    assert list(specs).index('foxglove_bridge') < list(specs).index('mocap_bridge')
    # The TF node runs, like every node, under the session's namespace, with the mocap file.
    assert session.namespace == '/swimmer'
    assert specs['frames'].parameters['mocap_config'] == str(session.mocap)


@pytest.mark.parametrize(
    'override,key',
    [
        ('foxglove.port=70000', 'foxglove.port'),
        ('foxglove.port=-1', 'foxglove.port'),
        ('foxglove.port=8765.5', 'foxglove.port'),
        ('foxglove.enabled=maybe', 'foxglove.enabled'),
        ('foxglove.prot=1', 'foxglove.prot'),
    ],
)
def test_bad_live_view_settings_are_refused_in_one_line(override, key):
    with pytest.raises(SessionError) as refused:
        load(CONFIG / 'session_sim_3link.yaml', [override])
    (line,) = str(refused.value).splitlines()
    assert key in line


def test_overrides_are_parsed_as_yaml_and_applied():
    session = load(
        CONFIG / 'session_sim_3link.yaml',
        ['gait.amplitude=0.5', 'nodes.model.delta=1', 'recording.enabled=false'],
    )
    assert session.gait['amplitude'] == 0.5
    assert session.nodes['model']['delta'] == 1
    assert 'recorder' not in session.enabled_nodes
    gait = session.node_specs(ENDPOINTS)[-1]
    assert gait.name == 'gait_generator' and gait.parameters['autostart_subscribers'] == 2


@pytest.mark.parametrize(
    'text,reason',
    [
        ('session: [1, 2', 'not valid YAML'),
        ('other: {}', 'session: missing'),
        (f'session: {{robot: {CONFIG}/robot_3link.yaml}}', 'session.servos: missing'),
    ],
)
def test_broken_descriptions_are_rejected_with_the_reason(tmp_path, text, reason):
    path = tmp_path / 's.yaml'
    path.write_text(text)
    with pytest.raises(SessionError, match=reason):
        load(path)


def test_unknown_family_node_and_missing_file_are_rejected(tmp_path):
    text = (CONFIG / 'session_sim_3link.yaml').read_text()
    text = text.replace(': robot_', f': {CONFIG}/robot_').replace(
        ': servos_', f': {CONFIG}/servos_'
    )
    text = text.replace(': mocap_', f': {CONFIG}/mocap_')
    for bad, reason in (
        (text.replace('harmonic_3link', 'wiggle'), "'wiggle' is not one of the choices"),
        (text.replace('    model: {', '    modle: {'), r"unknown key \(did you mean 'model'\?\)"),
        (text.replace('servos_3link', 'nope'), 'session.servos: .*nope.yaml: cannot read'),
    ):
        path = tmp_path / 'bad_session.yaml'
        path.write_text(bad)
        with pytest.raises(SessionError, match=reason):
            load(path)


def test_launch_plan_uses_the_same_description_with_loopback_sim_endpoints(tmp_path):
    plan = launch_plan(CONFIG / 'session_sim_3link.yaml', ['gait.amplitude=0.6'], tmp_path)
    assert plan.hardware_command == ['--config', str(tmp_path / SIM_FILE)]
    # The simulated hardware's own file: the overrides applied, the loopback ports.
    section = load_sim_setup(tmp_path / SIM_FILE)
    assert section.gait.amplitude == 0.6
    assert (section.serial_tcp_port, section.natnet_port) == (SIM_SERIAL_TCP_PORT, SIM_NATNET_PORT)
    by_name = {s.name: s for s in plan.nodes}
    assert by_name['servo_driver'].parameters['port'].startswith('socket://127.0.0.1:')
    assert by_name['gait_generator'].parameters['amplitude'] == 0.6
    real = launch_plan(CONFIG / 'session_real_3link.yaml')
    assert real.hardware_command == []
    assert {s.name: s for s in real.nodes}['servo_driver'].parameters['port'] == '/dev/ttyUSB0'


def test_the_resolved_description_loads_to_the_same_session(tmp_path):
    """Every path absolute, every override applied, every default filled: the resolved
    file is a session file of its own that loads to the same values, from anywhere."""
    overrides = ['gait.amplitude=0.5', 'hardware.sim.preset=lab', 'hardware.sim.walls.friction=0']
    session = load(CONFIG / 'session_sim_3link.yaml', overrides)
    resolved = session.effective()['session']
    for key in ('robot', 'servos', 'mocap'):
        assert Path(resolved[key]).is_absolute() and Path(resolved[key]).is_file()
    assert resolved['gait']['amplitude'] == 0.5
    sim = resolved['hardware']['sim']
    assert sim['drag']['enabled'] is True and sim['walls'] == {'enabled': True, 'friction': 0.0}
    assert resolved['nodes']['gait_generator'] == {'rate': 50.0}  # only what the file sets
    assert resolved['recording']['split_size_mb'] == 0.0 and resolved['ros']['domain_id'] == 'auto'
    path = tmp_path / 'elsewhere' / 'session.resolved.yaml'
    path.parent.mkdir()
    path.write_text(session.effective_yaml())
    again = load(path)
    assert again.effective() == session.effective()
    moved = session.at(path)
    assert moved.path == path and moved.text == path.read_text()
    assert moved.node_specs(ENDPOINTS) != session.node_specs(ENDPOINTS)  # the recorder's file
    assert [s.parameters for s in moved.node_specs(ENDPOINTS) if s.name != 'recorder'] == [
        s.parameters for s in session.node_specs(ENDPOINTS) if s.name != 'recorder'
    ]


def test_the_limits_in_force_are_the_tighter_of_robot_and_servos(tmp_path):
    servos = yaml.safe_load((CONFIG / 'servos_3link.yaml').read_text())
    joint = servos['servo_calibration']['joints'][0]
    robot = load_robot(CONFIG / 'robot_3link.yaml')
    joint['upper'] = float(robot.upper[0]) - 0.1
    joint['max_rate'] = float(robot.max_rate[0]) + 1.0
    path = tmp_path / 'servos.yaml'
    path.write_text(yaml.safe_dump(servos))
    session = load(CONFIG / 'session_sim_3link.yaml', [f'servos={path}'])
    first = session.limits[0]
    assert first.upper == pytest.approx(robot.upper[0] - 0.1)
    assert first.max_rate == pytest.approx(robot.max_rate[0])
    assert 'upper from the servos' in first.source and 'max_rate from the robot' in first.source
    assert session.robot_config.upper[0] == first.upper  # one computation, the same values
    gait = {s.name: s for s in session.node_specs(ENDPOINTS)}['gait_generator']
    assert gait.parameters['upper'][0] == first.upper


def test_a_simulated_session_resolves_into_the_sim_hardware_file(tmp_path):
    overrides = ['hardware.sim.mocap_rate=120', 'gait.frequency=0.5']
    path = resolve_sim_config(
        CONFIG / 'session_sim_3link.yaml', overrides, tmp_path / 'sim.yaml', serial_tcp_port=0
    )
    document = yaml.safe_load(path.read_text())
    assert list(document) == ['sim_hardware']  # only its own section, no session keys
    setup = load_sim_setup(path)
    session = load(CONFIG / 'session_sim_3link.yaml', overrides)
    assert setup.settings == session.sim_settings and setup.settings.mocap_rate == 120.0
    assert setup.gait == session.config.gait and setup.serial_tcp_port == 0
    assert setup.robot.joint_names == session.robot_config.joint_names
    assert setup.calibration.names == session.calibration.names
    assert sim_setup_of(session).settings == setup.settings  # in-process: the same setup
    # Refused by the session loader, in one line naming the session key.
    with pytest.raises(SessionError) as refused:
        resolve_sim_config(
            CONFIG / 'session_sim_3link.yaml', ['hardware.sim.pool_dleta=1'], tmp_path / 'x'
        )
    (line,) = str(refused.value).splitlines()
    assert 'session.hardware.sim.pool_dleta' in line and not (tmp_path / 'x').exists()
    with pytest.raises(SessionError, match='session.hardware.kind: is not sim'):
        resolve_sim_config(CONFIG / 'session_real_3link.yaml', [], tmp_path / 'y')
