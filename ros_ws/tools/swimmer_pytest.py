"""The project's pytest plugin (loaded by ros_ws/pytest.ini for every test directory).

Fixtures that package tests and cross-package tests share: child processes that are always
reaped, the built environment's interpreter, a probe node on the ROS graph (ros_probe.py),
and the guard that keeps ROS traffic to this run (its own ROS_DOMAIN_ID, discovery on this
machine only).
"""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Callable, Iterator
from typing import TYPE_CHECKING

import pytest

if TYPE_CHECKING:
    from ros_probe import RosProbe

STOP_TIMEOUT = 10.0  # s a child gets after SIGTERM before it is killed


@pytest.fixture(scope='session', autouse=True)
def ros_isolation() -> None:
    """Refuse to run on the default domain or with discovery beyond this host."""
    if os.environ.get('ROS_AUTOMATIC_DISCOVERY_RANGE') != 'LOCALHOST' or not os.environ.get(
        'ROS_DOMAIN_ID'
    ):
        pytest.exit('run the tests through ros_ws/swimmer test (ROS isolation not set)', 2)


@pytest.fixture
def spawn() -> Iterator[Callable[..., subprocess.Popen]]:
    """Start child processes (text, stderr merged into stdout unless given); at teardown
    each still running gets SIGTERM, then SIGKILL, and is reaped."""
    procs: list[subprocess.Popen] = []

    def start(*args, **kwargs) -> subprocess.Popen:
        kwargs.setdefault('stdout', subprocess.PIPE)
        kwargs.setdefault('stderr', subprocess.STDOUT)
        kwargs.setdefault('text', True)
        procs.append(subprocess.Popen([str(a) for a in args], **kwargs))
        return procs[-1]

    yield start
    for proc in procs:
        if proc.poll() is None:
            proc.terminate()
    for proc in procs:
        try:
            proc.communicate(timeout=STOP_TIMEOUT)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.communicate()


@pytest.fixture(scope='session')
def python() -> str:
    """The interpreter of the built environment."""
    return sys.executable


@pytest.fixture
def ros_probe(request: pytest.FixtureRequest) -> Iterator[RosProbe]:
    """A probe node (own context and executor thread) named for the test; closed at teardown.
    Imported here, not at the top: tests of the pure modules never load rclpy."""
    from ros_probe import RosProbe

    probe = RosProbe(f'probe_{os.getpid()}_{request.node.name.split("[")[0]}'[:200])
    yield probe
    probe.close()


class LogLines:
    """A log for the pure cores' tests (the Log protocol): keeps its lines as (level, text)."""

    def __init__(self) -> None:
        self.lines: list[tuple[str, str]] = []

    def __getattr__(self, level: str) -> Callable[[str], None]:
        return lambda message: self.lines.append((level, message))

    def said(self, words: str) -> list[str]:
        """Every line that contains `words`."""
        return [text for _, text in self.lines if words in text]
