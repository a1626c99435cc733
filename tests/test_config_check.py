"""Strict configuration: every bad file or override is one line, exit 2, nothing started.

Each bad input runs the real session runner (`python -m swimmer_bringup.session`, not its
--check) on a copy of the shipped configs with one mistake in it: it must exit 2 with one
line on stderr naming the key, write nothing (no run folder, the copied files
untouched) and start no process. The shipped sessions and every command of the README's
configuration section must pass the check.
"""

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import psutil
import pytest
import yaml

ROOT = Path(__file__).resolve().parents[1]
CONFIG = ROOT / 'swimmer_bringup' / 'config'
EXIT_CONFIG = 2

JOINT_1_SERVO = 'name: joint_1, channel: 0, neutral: 1024, counts_per_rad: 587.0'
JOINT_1_ROBOT = '{name: joint_1, lower: -1.2, upper: 1.2, max_rate: 6.0}'
RECORDING_SECTION = (
    '  recording:\n'
    '    enabled: true\n'
    '    directory: runs            # relative to the working directory\n'
    '    topics: []                 # empty: every topic in the graph\n'
    '    split_size_mb: 0           # 0: one file\n'
)

# id: (edits {file: (old, new)}, --set overrides, extra arguments, the key the line must name)
CASES = {
    # typos at every level
    'set-gait-typo': ({}, ['gait.amplitdue=0.6'], [], 'session.gait.amplitdue'),
    'section-typo': (
        {'session': ('  recording:\n', '  recordng:\n')},
        [],
        [],
        'session.recordng',
    ),
    'safety-param-typo': (
        {},
        ['nodes.servo_driver.watchdog_timout=2'],
        [],
        'session.nodes.servo_driver.watchdog_timout',
    ),
    'model-param-typo': ({}, ['nodes.model.dleta=0.1'], [], 'session.nodes.model.dleta'),
    'node-name-typo': (
        {'session': ('    model: {delta', '    modle: {delta')},
        [],
        [],
        'session.nodes.modle',
    ),
    'sim-typo': ({}, ['hardware.sim.pool_dleta=0.1'], [], 'session.hardware.sim.pool_dleta'),
    'robot-typo': ({'robot': ('  delta: 0.05', '  delt: 0.05')}, [], [], 'robot.delt'),
    'robot-joint-typo': (
        {'robot': ('max_rate: 6.0}   #', 'max_rat: 6.0}   #')},
        [],
        [],
        'robot.joints[0].max_rat',
    ),
    'servo-typo': (
        {'servos': (JOINT_1_SERVO, JOINT_1_SERVO.replace('channel', 'chanel'))},
        [],
        [],
        'servo_calibration.joints[0].chanel',
    ),
    'servo-root-typo': (
        {'servos': ('  bandwidth: 4.0', '  bandwith: 4.0')},
        [],
        [],
        'servo_calibration.bandwith',
    ),
    'mocap-typo': ({'mocap': ('  up_axis: y', '  up_axs: y')}, [], [], 'mocap.up_axs'),
    # wrong types
    'number-abc': ({}, ['gait.amplitude=abc'], [], 'session.gait.amplitude'),
    'list-for-number': (
        {'session': ('    phase: 0.25 ', '    phase: [0.25] ')},
        [],
        [],
        'session.gait.phase',
    ),
    'bool-for-section': (
        {'session': (RECORDING_SECTION, '  recording: yes\n')},
        [],
        [],
        'session.recording',
    ),
    'yes-for-bool': ({}, ['recording.enabled=yes'], [], 'session.recording.enabled'),
    'int-for-bool': ({}, ['nodes.servo_driver.arm_on_start=1'], [], 'arm_on_start'),
    'abc-for-safety-param': (
        {},
        ['nodes.servo_driver.watchdog_timeout=abc'],
        [],
        'session.nodes.servo_driver.watchdog_timeout',
    ),
    'string-for-servo-number': (
        {'servos': ('counts_per_rad: 587.0, lower: -1.2', "counts_per_rad: '587', lower: -1.2")},
        [],
        [],
        'servo_calibration.joints[0].counts_per_rad',
    ),
    'string-for-robot-number': (
        {'robot': (JOINT_1_ROBOT, JOINT_1_ROBOT.replace('lower: -1.2', 'lower: abc'))},
        [],
        [],
        'robot.joints[0].lower',
    ),
    'string-for-mocap-id': (
        {'mocap': ('name: link_1, id: 1}', "name: link_1, id: '1'}")},
        [],
        [],
        'mocap.rigid_bodies[0].id',
    ),
    'unsupported-version': (
        {},
        ['hardware.sim.natnet_version=2.0'],
        [],
        'session.hardware.sim.natnet_version',
    ),
    # floats for integers
    'float-cycles': ({}, ['gait.cycles=2.5'], [], 'session.gait.cycles'),
    'float-channels': (
        {},
        ['nodes.servo_driver.dsm_channels=6.5'],
        [],
        'session.nodes.servo_driver.dsm_channels',
    ),
    'float-servo-channel': (
        {'servos': ('channel: 0,', 'channel: 0.0,')},
        [],
        [],
        'servo_calibration.joints[0].channel',
    ),
    'float-base-link': (
        {'robot': ('  base_link: 1 ', '  base_link: 1.5 ')},
        [],
        [],
        'robot.base_link',
    ),
    # out of range
    'frequency-range': ({}, ['gait.frequency=100'], [], 'session.gait.frequency'),
    'ramp-zero': ({}, ['gait.ramp_cycles=0'], [], 'session.gait.ramp_cycles'),
    'pool-delta-zero': ({}, ['hardware.sim.pool_delta=0'], [], 'session.hardware.sim.pool_delta'),
    'drop-rate-one': ({}, ['hardware.sim.drop_rate=1'], [], 'session.hardware.sim.drop_rate'),
    'start-pose-short': ({}, ['hardware.sim.start_pose=[1, 2]'], [], 'hardware.sim.start_pose'),
    'domain-id': ({}, ['ros.domain_id=200'], [], 'session.ros.domain_id'),
    'foxglove-port': ({}, ['foxglove.port=70000'], [], 'session.foxglove.port'),
    'robot-limit-range': (
        {'robot': (JOINT_1_ROBOT, JOINT_1_ROBOT.replace('upper: 1.2', 'upper: 5.0'))},
        [],
        [],
        'robot.joints[0].upper',
    ),
    'mocap-up-axis': ({'mocap': ('up_axis: y', 'up_axis: x')}, [], [], 'mocap.up_axis'),
    'mocap-link-index': (
        {'mocap': ('{link: 2, name: link_3', '{link: 5, name: link_3')},
        [],
        [],
        'mocap.rigid_bodies[2].link',
    ),
    'unknown-family': ({}, ['gait.family=harmonic3'], [], 'session.gait.family'),
    'hardware-kind': ({}, ['hardware.kind=rea'], [], 'session.hardware.kind'),
    # conflicting limits, too-fast gaits, aliasing
    'amplitude-beyond-limits': ({}, ['gait.amplitude=1.3'], [], 'session.gait.amplitude'),
    'offset-beyond-limits': ({}, ['gait.offset=0.5'], [], 'session.gait.amplitude'),
    'servo-limits-tighter': (
        {'servos': ('upper: 1.2, max_rate: 6.0}\n', 'upper: 0.5, max_rate: 6.0}\n')},
        [],
        [],
        'session.gait.amplitude',
    ),
    'too-fast-for-rate-limit': ({}, ['gait.frequency=1.5'], [], 'session.gait.frequency'),
    'beyond-servo-bandwidth': (
        {},
        ['gait.frequency=3', 'gait.amplitude=0.1'],
        [],
        'session.gait.frequency',
    ),
    'aliasing-setpoints': ({}, ['nodes.gait_generator.rate=2'], [], 'session.gait.frequency'),
    'aliasing-servo-frames': (
        {},
        ['nodes.servo_driver.frame_period=0.1', 'gait.frequency=1.2', 'gait.amplitude=0.3'],
        [],
        'session.gait.frequency',
    ),
    'watchdog-too-short': (
        {},
        ['nodes.servo_driver.watchdog_timeout=0.03'],
        [],
        'session.nodes.servo_driver.watchdog_timeout',
    ),
    'derived-parameter': (
        {},
        ['nodes.gait_generator.robot_config=other.yaml'],
        [],
        'session.nodes.gait_generator.robot_config',
    ),
    # the external-command policy is session.ros.allow_external_commands, nowhere under nodes:
    **{
        f'policy-{node}-{key}': ({}, [f'nodes.{node}.{key}={value}'], [], f'nodes.{node}.{key}')
        for node, key, value in (
            ('servo_driver', 'allow_external_commands', 'true'),
            ('servo_driver', 'gait_source', "''"),
            ('servo_driver', 'command_key_file', "''"),
            ('gait_generator', 'allow_external_commands', 'true'),
            ('gait_generator', 'source', 'console'),
            ('gait_generator', 'command_key_file', '/tmp/other.key'),
            ('steering', 'allow_external_commands', 'true'),
            ('steering', 'command_key_file', "''"),
        )
    },
    'real-key-in-sim': ({}, ['hardware.serial_port=/dev/ttyUSB0'], [], 'hardware.serial_port'),
    # names, channels and counts across files
    'joint-names-differ': (
        {'robot': ('{name: joint_1,', '{name: elbow_1,')},
        [],
        [],
        'session.servos',
    ),
    'servo-joint-missing': (
        {'servos': ('    - {name: joint_2, channel: 1', '#    - {name: joint_2, channel: 1')},
        [],
        [],
        'session.servos',
    ),
    'duplicate-channel': (
        {'servos': ('name: joint_2, channel: 1,', 'name: joint_2, channel: 0,')},
        [],
        [],
        'servo_calibration.joints',
    ),
    'channel-beyond-receiver': (
        {'servos': ('name: joint_2, channel: 1,', 'name: joint_2, channel: 9,')},
        [],
        [],
        'session.nodes.servo_driver.dsm_channels',
    ),
    'link-without-rigid-body': (
        {'mocap': ('    - {link: 2, name: link_3, id: 3}\n', '')},
        [],
        [],
        'mocap.rigid_bodies',
    ),
    'servos-of-another-robot': ({}, ['servos=servos_5link.yaml'], [], 'session.servos'),
    'ros-namespace-space': ({}, ["ros.namespace='my robot/x'"], [], 'session.ros.namespace'),
    'ros-namespace-slashes': ({}, ['ros.namespace=lab//swimmer/'], [], 'session.ros.namespace'),
    'ros-namespace-digit': ({}, ['ros.namespace=lab/2nd'], [], 'session.ros.namespace'),
    'joints-for-links': (
        {'robot': ('    - {name: joint_2, lower', '#    - {name: joint_2, lower')},
        [],
        [],
        'robot.joints',
    ),
    # missing and unreadable files, unwritable run folders, malformed overrides
    'missing-robot-file': ({}, ['robot=absent.yaml'], [], 'session.robot'),
    'unreadable-servo-file': ({}, ['servos=.'], [], 'session.servos'),
    'missing-session-file': ({}, [], ['SESSION=absent_session.yaml'], 'absent_session.yaml'),
    'broken-yaml': ({'mocap': ('rigid_bodies:', 'rigid_bodies: [')}, [], [], 'mocap_3link.yaml'),
    'run-folder-is-a-file': ({}, [], ['--runs', 'FILE'], 'recording.directory'),
    'recording-under-a-file': (
        {},
        ['recording.directory=FILE/runs'],
        [],
        'session.recording.directory',
    ),
    'malformed-override': ({}, ['gait.amplitude'], [], 'gait.amplitude'),
}


def copy_configs(tmp_path: Path) -> dict[str, Path]:
    for source in CONFIG.glob('*.yaml'):
        shutil.copy(source, tmp_path / source.name)
    (tmp_path / 'FILE').write_text('a file, not a folder\n')
    return {
        'session': tmp_path / 'session_sim_3link.yaml',
        'robot': tmp_path / 'robot_3link.yaml',
        'servos': tmp_path / 'servos_3link.yaml',
        'mocap': tmp_path / 'mocap_3link.yaml',
    }


def snapshot(folder: Path) -> dict[str, tuple[int, int]]:
    return {str(p): (p.stat().st_size, p.stat().st_mtime_ns) for p in folder.rglob('*')}


def test_at_least_forty_bad_inputs():
    assert len(CASES) >= 40


@pytest.mark.parametrize('case', CASES)
def test_bad_input_is_one_line_exit_2_nothing_started_nothing_written(tmp_path, case):
    edits, overrides, extra, key = CASES[case]
    files = copy_configs(tmp_path)
    for name, (old, new) in edits.items():
        text = files[name].read_text()
        assert old in text, f'{case}: {old!r} not in {files[name].name}'
        files[name].write_text(text.replace(old, new, 1))
    session = files['session']
    args = []
    for item in extra:
        if item.startswith('SESSION='):
            session = tmp_path / item.split('=', 1)[1]
        else:
            args.append(str(tmp_path / item) if item == 'FILE' else item)
    sets = [f'--set={o.replace("FILE", str(tmp_path / "FILE"))}' for o in overrides]
    runs = tmp_path / 'runs'
    command = [sys.executable, '-m', 'swimmer_bringup.session', str(session), *sets, *args]
    if '--runs' not in args and not any(o.startswith('recording.directory') for o in overrides):
        command += ['--runs', str(runs)]
    before = snapshot(tmp_path)
    result = subprocess.run(
        command, capture_output=True, text=True, timeout=60, cwd=tmp_path, check=False
    )
    lines = result.stderr.strip().splitlines()
    assert result.returncode == EXIT_CONFIG, result.stderr
    assert len(lines) == 1, result.stderr
    assert key in lines[0], lines[0]
    if case.startswith('policy-'):  # says where the policy is set
        assert 'session.ros.allow_external_commands' in lines[0], lines[0]
    assert 'Traceback' not in result.stderr and result.stdout == ''
    assert not runs.exists()
    assert snapshot(tmp_path) == before
    strays = [
        p
        for p in psutil.process_iter(['cmdline'])
        if str(tmp_path) in ' '.join(p.info['cmdline'] or [])
    ]
    assert strays == []


def test_error_lines_name_file_line_key_and_what_is_allowed(tmp_path):
    files = copy_configs(tmp_path)
    files['robot'].write_text(files['robot'].read_text().replace('  delta: 0.05', '  delt: 0.05'))
    result = subprocess.run(
        [sys.executable, '-m', 'swimmer_bringup.session', '--check', str(files['session'])],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    lines = files['robot'].read_text().splitlines()
    line = next(n for n, text in enumerate(lines, 1) if text.startswith('  delt:'))
    assert result.stderr.strip() == (
        f"{files['robot']}:{line}: robot.delt: unknown key (did you mean 'delta'?); "
        'allowed: keys name, base_link, links, joints, delta'
    )
    result = subprocess.run(
        [
            sys.executable,
            '-m',
            'swimmer_bringup.session',
            '--check',
            str(files['session']),
            '--set',
            'gait.frequency=100',
        ],
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )
    assert result.stderr.strip() == (
        '--set gait.frequency=100: session.gait.frequency: 100 is out of range; '
        'allowed: a number in (0, 5] Hz'
    )


@pytest.mark.parametrize('path', sorted(CONFIG.glob('session_*.yaml')), ids=lambda p: p.name)
def test_shipped_sessions_pass_the_check_and_print_the_effective_description(path, tmp_path):
    result = subprocess.run(
        [sys.executable, '-m', 'swimmer_bringup.session', '--check', str(path)],
        capture_output=True,
        text=True,
        timeout=60,
        cwd=tmp_path,
        check=False,
    )
    assert result.returncode == 0, result.stderr
    effective = yaml.safe_load(result.stdout)['session']
    shipped = yaml.safe_load(path.read_text())['session']
    assert effective['gait']['amplitude'] == shipped['gait']['amplitude']
    assert Path(effective['robot']) == (path.parent / shipped['robot']).resolve()
    assert '# joint limits in force:' in result.stdout
    assert list(tmp_path.iterdir()) == []  # the check writes nothing


def readme_check_commands() -> list[list[str]]:
    text = (ROOT / 'README.md').read_text()
    section = text.split('## Configuration: checked before anything starts')[1].split('\n## ')[0]
    blocks = re.findall(r'```bash\n(.*?)```', section, re.S)
    return [shlex.split(line) for block in blocks for line in block.splitlines() if line]


@pytest.mark.parametrize('command', readme_check_commands(), ids=lambda c: ' '.join(c[-3:]))
def test_readme_examples_pass_the_check(command, tmp_path):
    assert command[:1] == ['ros_ws/swimmer'] and '--check' in command
    if command[1] == 'exec':
        argv = [sys.executable, *command[3:]]
    else:
        argv = [sys.executable, '-m', 'swimmer_bringup.experiments.demo', *command[2:]]
    result = subprocess.run(argv, capture_output=True, text=True, timeout=60, cwd=ROOT, check=False)
    assert result.returncode == 0, result.stderr
    assert yaml.safe_load(result.stdout)['session']['name']


def test_readme_overrides_pass_the_check():
    """Every `--set KEY=VALUE` quoted anywhere in the README is a key of the session schema."""
    from swimmer_bringup.session.description import load

    text = (ROOT / 'README.md').read_text()
    overrides = set(re.findall(r'--set[ =]([a-z_.]+=[^\s`"]+)', text))
    overrides |= set(re.findall(r'overrides:="([^"]+)"', text))
    assert len(overrides) >= 3
    for override in sorted(overrides):
        kind = 'real' if 'serial_port' in override else 'sim'
        load(CONFIG / f'session_{kind}_3link.yaml', [override])
