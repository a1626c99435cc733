"""The session description: loading, overrides, validation, and the nodes it starts."""

from pathlib import Path

import pytest

from swimmer_bringup.session.description import (
    START_ORDER,
    Endpoints,
    SessionError,
    launch_plan,
    load,
)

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


def test_launch_plan_uses_the_same_description_with_loopback_sim_endpoints():
    plan = launch_plan(CONFIG / 'session_sim_3link.yaml', ['gait.amplitude=0.6'])
    assert plan.hardware_command[:2] == ['--session', str(CONFIG / 'session_sim_3link.yaml')]
    assert '--set=gait.amplitude=0.6' in plan.hardware_command
    by_name = {s.name: s for s in plan.nodes}
    assert by_name['servo_driver'].parameters['port'].startswith('socket://127.0.0.1:')
    assert by_name['gait_generator'].parameters['amplitude'] == 0.6
    real = launch_plan(CONFIG / 'session_real_3link.yaml')
    assert real.hardware_command == []
    assert {s.name: s for s in real.nodes}['servo_driver'].parameters['port'] == '/dev/ttyUSB0'
