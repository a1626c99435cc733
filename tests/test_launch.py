"""pool.launch.py without ROS 2 launch installed: what it would start exists, from the same
description the session runner reads."""

import ast
import importlib.util
import os
from pathlib import Path

import pytest

from swimmer_bringup.session.description import SIM_FILE, Endpoints, launch_plan, load
from swimmer_driver.sim.configuration import load_sim_setup

ROOT = Path(__file__).resolve().parents[1]
SHARE = ROOT / 'ros_ws' / 'install' / 'swimmer_bringup' / 'share' / 'swimmer_bringup'
INSTALL = ROOT / 'ros_ws' / 'install'
SESSIONS = sorted((SHARE / 'config').glob('session_*.yaml'))


def executable(package: str, name: str) -> Path:
    return INSTALL / package / 'lib' / package / name


def test_launch_file_is_installed_and_builds_its_nodes_from_launch_plan():
    path = SHARE / 'launch' / 'pool.launch.py'
    tree = ast.parse(path.read_text())
    imported = {
        (node.module, alias.name)
        for node in ast.walk(tree)
        if isinstance(node, ast.ImportFrom)
        for alias in node.names
    }
    assert ('swimmer_bringup.session.description', 'launch_plan') in imported
    functions = {node.name for node in ast.walk(tree) if isinstance(node, ast.FunctionDef)}
    assert 'generate_launch_description' in functions
    if importlib.util.find_spec('launch_ros') is not None:  # a lab machine: really load it
        spec = importlib.util.spec_from_file_location('pool_launch', path)
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        assert module.generate_launch_description().entities


@pytest.mark.parametrize('session', SESSIONS, ids=[s.stem for s in SESSIONS])
def test_every_node_the_launch_file_would_start_is_installed(session, tmp_path):
    plan = launch_plan(session, directory=tmp_path)
    names = [spec.name for spec in plan.nodes]
    assert names == [spec.name for spec in load(session).node_specs(Endpoints('x', 'y'))]
    for spec in plan.nodes:
        exe = executable(spec.package, spec.executable)
        assert exe.is_file() and os.access(exe, os.X_OK), exe
    if load(session).simulated:
        assert executable('swimmer_driver', 'sim_hardware').is_file()
        assert plan.hardware_command == ['--config', str(tmp_path / SIM_FILE)]
        setup = load_sim_setup(tmp_path / SIM_FILE)
        assert setup.robot.joint_names == load(session).robot_config.joint_names
        assert setup.settings == load(session).sim_settings
    else:
        assert plan.hardware_command == []
