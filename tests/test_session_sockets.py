"""A simulated session binds every socket of its processes to the loopback interface.

It never needs the network: the simulated hardware's NatNet and servo port, the mocap
bridge's NatNet client, the live view's WebSocket and DDS itself (a Fast DDS profile the
runner writes into the run directory) all stay on 127.0.0.1. A short session runs; every
inet socket of the runner's process tree is read while it runs.
"""

import ipaddress
import socket
import subprocess
import sys
import time
from pathlib import Path

import psutil

ROOT = Path(__file__).resolve().parents[1]
SESSION = ROOT / 'swimmer_bringup' / 'config' / 'session_sim_3link.yaml'
SAMPLE_PERIOD = 0.5  # [s]
DDS_PROCESSES = 6  # the nodes of the session (recorder, frames, model, bridge, driver, gait)


def sockets_of(root: psutil.Process) -> set[tuple[str, str, str, int]]:
    """(process name, UDP/TCP, local address, port) of every bound inet socket of the tree."""
    found = set()
    for process in [root, *root.children(recursive=True)]:
        try:
            name = Path(process.cmdline()[1] if len(process.cmdline()) > 1 else process.name())
            for conn in process.net_connections(kind='inet'):
                if conn.laddr:
                    kind = 'UDP' if conn.type == socket.SOCK_DGRAM else 'TCP'
                    found.add((name.name, kind, conn.laddr.ip, conn.laddr.port))
        except (psutil.NoSuchProcess, psutil.AccessDenied, IndexError):
            continue
    return found


def test_every_socket_of_a_simulated_session_is_on_loopback(tmp_path):
    command = [
        sys.executable,
        '-m',
        'swimmer_bringup.session',
        str(SESSION),
        '--cycles',
        '1',
        '--set',
        'gait.frequency=1.0',
        '--set',
        'foxglove.enabled=true',
        '--runs',
        str(tmp_path),
    ]
    runner = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    seen: set[tuple[str, str, str, int]] = set()
    try:
        root = psutil.Process(runner.pid)
        deadline = time.monotonic() + 180.0
        while runner.poll() is None and time.monotonic() < deadline:
            seen |= sockets_of(root)
            time.sleep(SAMPLE_PERIOD)
    finally:
        if runner.poll() is None:
            runner.kill()
        output = runner.communicate()[0]
    assert runner.returncode == 0, output
    processes = {name for name, *_ in seen}
    assert len(processes) >= DDS_PROCESSES and any(kind == 'TCP' for _, kind, *_ in seen), seen
    outside = sorted(s for s in seen if not ipaddress.ip_address(s[2]).is_loopback)
    assert outside == [], f'{len(outside)} of {len(seen)} sockets off loopback: {outside}'
