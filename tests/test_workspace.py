"""The built workspace: every executable `ros2 run` would start is installed and starts."""

import configparser
import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
INSTALL = ROOT / 'ros_ws' / 'install'
SWIMMER = ROOT / 'ros_ws' / 'swimmer'
PYTHON_PACKAGES = ('swimmer_model', 'swimmer_driver', 'swimmer_bringup')
# What swimmer_bringup/doc/architecture.md and the issues name; each must be registered and
# installed.
REQUIRED = {
    'swimmer_model': ('gait_generator', 'model', 'steering'),
    'swimmer_driver': ('servo_driver', 'mocap_bridge', 'sim_hardware', 'sim_transmitter'),
    'swimmer_bringup': (
        'session',
        'recorder',
        'replay',
        'sweep',
        'mcap_to_csv',
        'frames',
        'foxglove_bridge',
        'bind',
        'preflight',
        'calibrate',
    ),
}


def registered() -> list[tuple[str, str]]:
    """(package, executable) for every console script in the installed egg-info."""
    found = []
    for package in PYTHON_PACKAGES:
        site = INSTALL / package / 'lib' / 'python3.11' / 'site-packages'
        for info in site.glob(f'{package}-*.egg-info/entry_points.txt'):
            parser = configparser.ConfigParser()
            parser.read(info)
            if parser.has_section('console_scripts'):
                found += [(package, name) for name in parser['console_scripts']]
    return found


def test_required_executables_are_registered():
    names = set(registered())
    missing = {(pkg, exe) for pkg, exes in REQUIRED.items() for exe in exes} - names
    assert not missing, f'not registered as entry points: {sorted(missing)}'


@pytest.mark.parametrize('package,executable', registered())
def test_executable_installed_where_ros2_run_looks_and_starts(package, executable):
    path = INSTALL / package / 'lib' / package / executable
    assert path.is_file() and os.access(path, os.X_OK), f'{path} is not an executable file'
    result = subprocess.run([str(path), '--help'], capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stdout + result.stderr
    assert 'usage' in result.stdout.lower()


def test_exec_runs_inside_the_built_environment():
    result = subprocess.run(
        [
            str(SWIMMER),
            'exec',
            'python',
            '-c',
            'import rclpy, swimmer_msgs.msg; print(swimmer_msgs.msg.JointSetpoints.STATE_RUNNING)',
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == '2'


def test_message_package_installed_with_its_definitions():
    share = INSTALL / 'swimmer_msgs' / 'share' / 'swimmer_msgs'
    for name in (
        'JointSetpoints',
        'Gait',
        'SwimmerState',
        'ModelPrediction',
        'CycleSummary',
        'ServoFrame',
        'LinkPose',
    ):
        assert (share / 'msg' / f'{name}.msg').is_file(), name
    assert (share / 'srv' / 'SetGait.srv').is_file()


def test_tf2_msgs_is_importable_with_the_standard_definition():
    """From /opt/ros where ROS is installed, else built by the workspace from its definition."""
    result = subprocess.run(
        [
            str(SWIMMER),
            'exec',
            'python',
            '-c',
            'from swimmer_model.recording.message_schemas import MessageDefinitions;'
            'from tf2_msgs.msg import TFMessage;'
            'print(TFMessage.__module__);'
            "print(MessageDefinitions().get('tf2_msgs/msg/TFMessage').text.splitlines()[0])",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.splitlines()[-1] == 'geometry_msgs/TransformStamped[] transforms'
