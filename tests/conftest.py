"""Shared fixtures for the cross-package tests: processes, ROS isolation, shared data."""

import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SHARED = ROOT.parent / 'shared'
INSTALL = ROOT / 'ros_ws' / 'install'


@pytest.fixture(scope='session', autouse=True)
def ros_isolation() -> None:
    """Refuse to run ROS tests on the default domain or with discovery beyond this host."""
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST' or not os.environ.get(
        'ROS_DOMAIN_ID'
    ):
        pytest.exit('run the tests through ros_ws/swimmer test (ROS isolation not set)', 2)


@pytest.fixture
def spawn() -> Iterator:
    """Start child processes that are always terminated (then killed) at teardown."""
    procs: list[subprocess.Popen] = []

    def start(*args: str, **kwargs) -> subprocess.Popen:
        kwargs.setdefault('stdout', subprocess.PIPE)
        kwargs.setdefault('stderr', subprocess.STDOUT)
        kwargs.setdefault('text', True)
        proc = subprocess.Popen(list(args), **kwargs)
        procs.append(proc)
        return proc

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()
    for proc in procs:
        try:
            proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@pytest.fixture(scope='session')
def python() -> str:
    """The interpreter of the built environment."""
    return sys.executable


@pytest.fixture(scope='session')
def shared_natnet() -> Path:
    """../shared/data/natnet, or a skip where the clone has no ../shared (a user's clone)."""
    path = SHARED / 'data' / 'natnet'
    if not path.is_dir():
        pytest.skip(f'{path} is absent (only the project workplace has ../shared)')
    return path
